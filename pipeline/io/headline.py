"""Headline metrics: the part of a stage's full summary that goes to its DVC metrics file.

DVC metrics are headline numbers (``dvc metrics show``/``diff`` print every key of every file); every stage writes
its full summary to ``metrics/summaries/<file>`` (a cached DVC output, not a DVC metric) and the part that
:data:`pipeline.io.metric_keys.HEADLINE` names to ``metrics/<file>`` (:func:`write_metrics`). :func:`select`
keeps the keys of a summary that a :data:`Spec` names, so the metrics file is a strict subset of the summary
with the same key paths (``controllers.<name>.<key>`` means the same in both).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Mapping, Sequence, Union

#: A selection: ``True`` keeps the whole value; a sequence of key names or regular expressions (``re.fullmatch``)
#: keeps those keys of a mapping (an item of the sequence may be a ``{pattern: sub-spec}`` mapping); a mapping ``{key pattern: sub-spec}`` recurses; ``{"*": sub-spec}`` applies to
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
    out = {}
    for key, v in value.items():
        for item in spec:
            if isinstance(item, Mapping):
                sub = next((s for p, s in item.items() if _matches(p, key)), None)
                if sub is not None:
                    out[key] = select(v, sub)
                    break
            elif _matches(item, key):
                out[key] = v
                break
    return out


def headline(file_name: str, summary: dict) -> dict:
    """What DVC metrics file ``file_name`` (e.g. ``train_flap4.json``) holds of the stage's full ``summary``
    (:data:`pipeline.io.metric_keys.HEADLINE`)."""
    from pipeline.io.metric_keys import headline_spec

    return select(summary, headline_spec(file_name))


SUMMARIES = "summaries"
"""The folder, inside the metrics folder, of the stages' full summaries (cached DVC outputs, not DVC metrics)."""


def summaries_dir(metrics_dir: str | os.PathLike) -> Path:
    """``<metrics_dir>/summaries``: where the full summaries of the metrics files in ``metrics_dir`` are."""
    return Path(metrics_dir) / SUMMARIES


def summary_file(metrics_file: str | os.PathLike) -> Path:
    """``metrics/<file>`` -> ``metrics/summaries/<file>``: the full summary behind a metrics file."""
    return summaries_dir(Path(metrics_file).parent) / Path(metrics_file).name


def write_metrics(stage, metrics_file: str | os.PathLike, summary: dict) -> None:
    """Write a stage's full ``summary`` to :func:`summary_file` and its :func:`headline` to ``metrics_file``
    (both declared outputs of ``stage``, a :class:`pipeline.io.stage.Stage`)."""
    from pipeline.io.atomic import write_json

    write_json(stage.out(summary_file(metrics_file)), summary)
    write_json(stage.out(metrics_file), headline(Path(metrics_file).name, summary))
