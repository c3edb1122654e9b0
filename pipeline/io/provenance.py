"""Which composed config made an input: recorded in the file, checked by the stage that reads it.

``params.yaml`` is the composition of ``conf/`` (with a profile or not: ``compose +profile=ci``), and a stage's
inputs may come from another composition (a workspace composed for the tiny profile, then ``dvc exp run`` without
``-S +profile=ci``; a sweep over ``data/models`` of another run). The writer records the config groups that its
output depends on (:data:`CONFIG_ATTR`, JSON); the reader compares them with its own (:func:`check_made_with`)
and names the first key that differs, instead of training on a model of another wing.
"""

from __future__ import annotations

import json
from typing import Any, Iterator, Mapping

from pipeline.io.errors import InputError

CONFIG_ATTR = "made_with_config"
"""Attribute (netCDF) or key (JSON) holding the recorded config groups, as JSON."""


def differences(recorded: Any, current: Any, prefix: str = "") -> Iterator[tuple[str, Any, Any]]:
    """``(dotted key, recorded value, current value)`` for every leaf where the two configs differ (a key missing
    on one side reads ``None`` there); mappings are compared key by key, everything else by value."""
    if isinstance(recorded, Mapping) and isinstance(current, Mapping):
        for key in sorted(set(recorded) | set(current), key=str):
            yield from differences(recorded.get(key), current.get(key), f"{prefix}{key}.")
    elif recorded != current:
        yield prefix[:-1], recorded, current


def check_made_with(source: str, recorded_json: str | None, current: Mapping[str, Any],
                    remedy: str = "rerun the stage that writes it (dvc repro), or compose the profile it was made "
                                  "with") -> None:
    """Raise :class:`InputError` naming ``source`` and the first differing key when the config recorded in
    ``source`` (``recorded_json``, from :data:`CONFIG_ATTR`) is not ``current`` (plain containers); a file that
    records none (written before this check existed) passes."""
    if not recorded_json:
        return
    recorded = json.loads(recorded_json)
    found = list(differences(recorded, json.loads(json.dumps(current))))
    if found:
        key, was, now = found[0]
        more = f" (and {len(found) - 1} more keys)" if len(found) > 1 else ""
        error = InputError(source, key, f"the value of params.yaml, {now!r}",
                           f"{was!r}: the file was made by another composed config{more}")
        error.hint = remedy
        raise error
