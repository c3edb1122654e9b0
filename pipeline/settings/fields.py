"""Field declarations with ranges, and the check that applies them to a typed configuration.

OmegaConf checks the *types* of a structured config (and rejects unknown keys); the ranges (``gt``, ``ge``,
``lt``, ``le``, ``choices``, ``nonempty``, ``increasing``) are declared here as field metadata and checked by
:func:`check_fields` on the instantiated dataclasses, with the dotted key path in every error.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from omegaconf import MISSING

from pipeline.io.errors import ConfigError

_CHECKS = ("gt", "ge", "lt", "le", "choices", "nonempty", "increasing", "bool")


def value(*, gt: float | None = None, ge: float | None = None, lt: float | None = None, le: float | None = None,
          choices: tuple | None = None, nonempty: bool = False, increasing: bool = False, default: Any = MISSING,
          doc: str = ""):
    """A dataclass field (required unless ``default``) whose value -- or every element of a list -- must satisfy
    the given bounds; ``nonempty``/``increasing`` apply to lists. ``doc`` says what it is (units)."""
    meta = {k: v for k, v in dict(gt=gt, ge=ge, lt=lt, le=le, choices=choices).items() if v is not None}
    if nonempty:
        meta["nonempty"] = True
    if increasing:
        meta["increasing"] = True
    meta["doc"] = doc
    return dataclasses.field(default=default, metadata=meta)


def flag(default: Any = MISSING, doc: str = ""):
    """A boolean field, checked strictly (declare it ``Any``: OmegaConf's ``bool`` would read 1, 2 or "yes" as
    true)."""
    return dataclasses.field(default=default, metadata={"bool": True, "doc": doc})


def positive(doc: str = "", **kw):
    """A number (or list of numbers) > 0."""
    return value(gt=0, doc=doc, **kw)


def non_negative(doc: str = "", **kw):
    """A number (or list of numbers) >= 0."""
    return value(ge=0, doc=doc, **kw)


def fraction(doc: str = "", **kw):
    """A number (or list) in [0, 1]."""
    return value(ge=0, le=1, doc=doc, **kw)


def _describe(meta: dict) -> str:
    parts = []
    for key, word in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        if key in meta:
            parts.append(f"{word} {meta[key]:g}")
    return "a number " + " and ".join(parts) if parts else "a valid value"


def _check_scalar(path: str, name: str, x: Any, meta: dict) -> None:
    if meta.get("bool"):
        if not isinstance(x, bool):
            raise ConfigError(path, name, "true or false", repr(x))
        return
    if "choices" in meta:
        if x not in meta["choices"]:
            raise ConfigError(path, name, f"one of {list(meta['choices'])}", repr(x))
        return
    if x is None or isinstance(x, (str, bool)) or not isinstance(x, (int, float)):
        return   # None of an Optional field; types are OmegaConf's business
    bad = (not math.isfinite(x)
           or ("gt" in meta and not x > meta["gt"]) or ("ge" in meta and not x >= meta["ge"])
           or ("lt" in meta and not x < meta["lt"]) or ("le" in meta and not x <= meta["le"]))
    if bad:
        raise ConfigError(path, name, _describe(meta), repr(x))


def check_fields(obj: Any, path: str) -> None:
    """Check the declared ranges of every field of the dataclass ``obj`` (recursively); ``path`` is its key."""
    for f in dataclasses.fields(obj):
        x = getattr(obj, f.name)
        key = f"{path}.{f.name}" if path else f.name
        meta = {k: v for k, v in f.metadata.items() if k in _CHECKS}
        if isinstance(x, (list, tuple)):
            if meta.get("nonempty") and not x:
                raise ConfigError(key, f.name, "a non-empty list", "[]")
            numbers = [v for v in x if isinstance(v, (int, float)) and not isinstance(v, bool)]
            if meta.get("increasing") and any(b <= a for a, b in zip(numbers, numbers[1:])):
                raise ConfigError(key, f.name, "strictly increasing values", repr(list(x)))
            for i, item in enumerate(x):
                if dataclasses.is_dataclass(item):
                    check_fields(item, f"{key}[{i}]")
                elif not isinstance(item, (list, dict)):
                    _check_scalar(f"{key}[{i}]", f.name, item, meta)
        elif isinstance(x, dict):
            for k, item in x.items():
                if dataclasses.is_dataclass(item):
                    check_fields(item, f"{key}.{k}")
                elif isinstance(item, (int, float)) and not isinstance(item, bool):
                    _check_scalar(f"{key}.{k}", f.name, item, meta)
        elif dataclasses.is_dataclass(x):
            check_fields(x, key)
        else:
            _check_scalar(key, f.name, x, meta)
    check = getattr(obj, "check", None)
    if callable(check):
        check(path)
