"""The side-by-side controller table: one row per controller of a metrics file, configured columns.

``report.controller_table`` names the section it belongs to, the metrics file (``controllers.json`` of the
``controllers`` stage: ``controllers.<name>`` entries, ``controller_order``) and the columns, each a ``label``,
an optional ``unit`` and the entry ``keys`` shown in it (several joined by " / "). A key an entry does not have
is shown as *missing*; a ``null`` value (e.g. a margin without a crossing) as "none". A column with
``referenced_by: <entry key>`` shows instead the number that entry key points to (``"<file>:<dotted.key>"``,
e.g. ``design_source`` -> ``metrics/timings/train_flap4.json:train_wall_s``: the design effort, a wall time that
the comparison names but does not hold). Labels and keys are templates of
:mod:`pipeline.io.metric_keys` (``{ref}``, ``{U}`` for one key per airspeed, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.io.errors import InputError
from pipeline.io.metric_keys import KeyContext, expand, expand_per_airspeed
from pipeline.settings import typed
from pipeline.settings.report import ControllerTableConfig
from pipeline.report.headline import lookup

MISSING = "missing"


@dataclass(frozen=True)
class TableColumn:
    label: str
    unit: str
    keys: tuple[str, ...]
    referenced_by: str | None = None   # entry key holding "<file>:<dotted.key>" of the value shown


@dataclass(frozen=True)
class ControllerTable:
    """Rendered-ready cells: ``rows`` is ``[(controller name, [cell text per column])]`` in table order."""

    section: str
    source: str                        # the metrics file, e.g. "controllers.json"
    columns: list[TableColumn]
    rows: list[tuple[str, list[str]]]


def cell_text(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    if isinstance(value, (int, str)):
        return str(value)
    return MISSING


def table_columns(table_cfg: ControllerTableConfig, context: KeyContext) -> list[TableColumn]:
    """The configured columns (typed by :mod:`pipeline.settings`) with their templates expanded for ``context``."""
    columns = []
    for i, c in enumerate(typed(table_cfg).columns):
        where = f"report.controller_table.columns[{i}]"
        keys = list(c.keys) or ([c.referenced_by] if c.referenced_by else [])
        if not str(c.label) or not keys:
            raise InputError(where, "label/keys", "a label and a non-empty keys list (or referenced_by)",
                             f"{c.label!r}, {c.keys!r}")
        columns.append(TableColumn(expand(str(c.label), context, f"{where}.label"), str(c.unit),
                                   tuple(expand_per_airspeed([str(k) for k in keys], context, f"{where}.keys")),
                                   str(c.referenced_by) if c.referenced_by else None))
    return columns


def _cell(entry: dict, key: str, column: TableColumn, metrics: dict[str, dict], prefix: str) -> str:
    if key not in entry:
        return MISSING
    if column.referenced_by is None:
        return cell_text(entry[key])
    reference = str(entry[key])
    reference = reference[len(prefix):] if prefix and reference.startswith(prefix) else reference
    value = lookup(metrics, reference) if ":" in reference else None
    return MISSING if value is None else cell_text(value)


def controller_table(table_cfg: ControllerTableConfig, metrics: dict[str, dict], context: KeyContext,
                     prefix: str = "metrics/") -> ControllerTable | None:
    """The table from ``metrics`` (file name -> JSON, as :func:`~pipeline.report.inputs.all_metrics` reads
    them), or None when its metrics file is absent; templates expanded for ``context``. ``prefix``: the metrics
    folder as it begins the references of ``referenced_by`` columns (stripped to find the file in ``metrics``)."""
    source = str(table_cfg.metrics_file)
    payload = metrics.get(source)
    if payload is None:
        return None
    entries = payload.get("controllers")
    if not isinstance(entries, dict) or not entries:
        raise InputError(f"metrics/{source}", "controllers", "a non-empty mapping of controller entries", repr(entries))
    order = list(payload.get("controller_order") or entries)
    unknown = [n for n in order if n not in entries]
    if unknown:
        raise InputError(f"metrics/{source}", "controller_order", "names of its controllers entries", str(unknown))
    order += [n for n in entries if n not in order]
    columns = table_columns(table_cfg, context)
    rows = [(name, [" / ".join(_cell(entries[name], k, c, metrics, prefix) for k in c.keys) for c in columns])
            for name in order]
    return ControllerTable(section=str(table_cfg.section), source=source, columns=columns, rows=rows)
