"""The headline table: this run's metrics next to the values the paper published.

Each row of ``report.headline`` names a quantity, the paper's value (text, as published, with an optional
numeric ``paper_range`` [low, high]) and one or more sources in this pipeline, each ``"<file>:<dotted.key>"``
into ``metrics/<file>`` (e.g. ``"verify.json:chirp_max_attenuation_db_30ms"``; integer parts index lists). Values are multiplied by the
row's ``scale`` (e.g. seconds -> hours). A source whose file or key is absent is reported as missing.
Quantities, labels and metric keys are templates of :mod:`pipeline.io.metric_keys` (``{ref}``, ``{ref_hz}``,
``{U_design}``, ...), filled from the run's :class:`~pipeline.io.metric_keys.KeyContext`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.io.errors import InputError
from pipeline.io.metric_keys import KeyContext, expand
from pipeline.settings.report import HeadlineRowConfig


@dataclass(frozen=True)
class HeadlineValue:
    label: str           # where the number comes from, e.g. "virtual wind tunnel"
    metric: str          # "<file>:<dotted.key>"
    value: float | None  # None: the metrics file or key does not exist (or is not a finite number)
    in_paper_range: bool | None


@dataclass(frozen=True)
class HeadlineRow:
    quantity: str
    unit: str
    paper: str
    paper_range: tuple[float, float] | None
    values: list[HeadlineValue]


def lookup(metrics: dict[str, dict], reference: str) -> float | None:
    """The number at ``"<file>:<dotted.key>"`` in ``metrics`` (file name -> JSON), or None where absent."""
    if ":" not in reference:
        raise InputError("report.headline", "metric", "'<file>:<dotted.key>'", repr(reference))
    file_name, key = reference.split(":", 1)
    node = metrics.get(file_name)
    for part in key.split("."):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]   # list entries by index, e.g. "controllers.lqg_flaps34.linear.0.x"
        else:
            return None
    if isinstance(node, bool) or not isinstance(node, (int, float)) or not math.isfinite(node):
        return None
    return float(node)


def headline_rows(rows_cfg: list[HeadlineRowConfig], metrics: dict[str, dict],
                  context: KeyContext) -> list[HeadlineRow]:
    """The rows of ``report.headline`` (typed by :mod:`pipeline.settings`) with their templates expanded for
    ``context`` and their values looked up in ``metrics`` (file name -> JSON)."""
    rows = []
    for i, row in enumerate(rows_cfg):
        paper_range = None
        if row.paper_range is not None:
            low, high = (float(v) for v in row.paper_range)
            if low > high:
                raise InputError(f"report.headline[{i}]", "paper_range", "[low, high] with low <= high",
                                 str(list(row.paper_range)))
            paper_range = (low, high)
        scale = float(row.scale)
        values = []
        where = f"report.headline[{i}]"
        for source in row.sources:
            metric = expand(str(source.metric), context, f"{where}.sources.metric")
            value = lookup(metrics, metric)
            if value is not None:
                value *= scale
            inside = None if value is None or paper_range is None else paper_range[0] <= value <= paper_range[1]
            values.append(HeadlineValue(expand(str(source.label), context, f"{where}.sources.label"), metric, value,
                                        inside))
        rows.append(HeadlineRow(expand(str(row.quantity), context, f"{where}.quantity"), str(row.unit),
                                str(row.paper), paper_range, values))
    return rows
