"""Checks shared by every input-file format: the format declaration and the wording of shape problems.

Each file format of the project (raw matrices, rig data, campaign) declares itself with a ``format_version``
(required) and a ``format_name`` (optional; checked when present), so a file written for another version -- or
for another tool -- is refused with a message instead of being half understood.
"""

from __future__ import annotations

from typing import Any, Sequence

from pipeline.io.errors import InputError


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        value = value.decode(errors="replace")
    return str(value).strip()


def same_version(found: Any, supported: str) -> bool:
    """``found`` names the version ``supported`` ("1", "1.0" and 1 are the same version)."""
    text = _text(found)
    if text == supported:
        return True
    try:
        return float(text) == float(supported)
    except ValueError:
        return False


def check_format(source: Any, name: Any | None, version: Any | None, expected_name: str,
                 supported_version: str, document: str) -> None:
    """Raise :class:`InputError` unless the file declares ``supported_version`` (and, if it names a format,
    ``expected_name``). ``document`` is where the format is described (for the message)."""
    if name is not None and _text(name) != expected_name:
        raise InputError(source, "format_name", f"'{expected_name}' ({document})", repr(_text(name)))
    if version is None:
        raise InputError(source, "format_version",
                         f"'{supported_version}', the version of the {expected_name} format this reader supports "
                         f"({document})", "missing")
    if not same_version(version, supported_version):
        raise InputError(source, "format_version",
                         f"'{supported_version}', the version of the {expected_name} format this reader supports "
                         f"({document})", repr(_text(version)))


def shape_words(shape: Sequence[int]) -> str:
    """``(78, 8)`` -> ``"78x8"``, ``()`` -> ``"a scalar"``."""
    return "x".join(str(int(n)) for n in shape) if len(shape) else "a scalar"


def shape_problem(found: Sequence[int], expected: Sequence[int]) -> str:
    """``"8x78"`` plus a hint where the fix is obvious (``"8x78: transposed?"``)."""
    text = shape_words(found)
    if len(found) == 2 and tuple(found) == tuple(expected)[::-1] and found[0] != found[1]:
        text += ": transposed?"
    return text
