"""Headline metrics: the part of a stage's full summary that goes to its DVC metrics file.

DVC metrics are headline numbers (``dvc metrics show``/``diff`` print every key of every file); a stage's
per-controller, per-airspeed detail goes to a data file beside its other outputs. :func:`select` keeps the keys
of a summary that a :data:`Spec` names, so the metrics file is a strict subset of the data file with the same
key paths (``controllers.<name>.<key>`` means the same in both).
"""

from __future__ import annotations

import re
from typing import Any, Mapping, Sequence, Union

#: A selection: ``True`` keeps the whole value; a sequence of key names or regular expressions (``re.fullmatch``)
#: keeps those keys of a mapping; a mapping ``{key pattern: sub-spec}`` recurses; ``{"*": sub-spec}`` applies to
#: every value of a mapping or every item of a list.
Spec = Union[bool, Sequence[str], Mapping[str, Any]]


def _matches(pattern: str, key: str) -> bool:
    return pattern == key or re.fullmatch(pattern, key) is not None


def select(value: Any, spec: Spec) -> Any:
    """The part of ``value`` (nested dicts/lists) that ``spec`` names (see :data:`Spec`)."""
    if spec is True:
        return value
    if isinstance(value, list):
        sub = spec.get("*") if isinstance(spec, Mapping) else None
        return [select(v, sub) for v in value] if sub is not None else value
    if not isinstance(value, Mapping):
        return value
    if isinstance(spec, Mapping):
        if "*" in spec:
            return {k: select(v, spec["*"]) for k, v in value.items()}
        out = {}
        for key, v in value.items():
            sub = next((s for p, s in spec.items() if _matches(p, key)), None)
            if sub is not None:
                out[key] = select(v, sub)
        return out
    return {k: v for k, v in value.items() if any(_matches(p, k) for p in spec)}
