"""The side-by-side controller table: one row per controller of a metrics file, configured columns.

``report.controller_table`` names the section it belongs to, the metrics file (``controllers.json`` of the
``controllers`` stage: ``controllers.<name>`` entries, ``controller_order``) and the columns, each a ``label``,
an optional ``unit`` and the entry ``keys`` shown in it (several joined by " / "). A key an entry does not have
is shown as *missing*; a ``null`` value (e.g. a margin without a crossing) as "none". A column with
``referenced_by: <entry key>`` shows instead the number that entry key points to (``"<file>:<dotted.key>"``,
e.g. ``design_source`` -> ``metrics/timings/train_flap4.json:train_wall_s``: the design effort, a wall time that
the comparison names but does not hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.io.errors import InputError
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


def table_columns(table_cfg) -> list[TableColumn]:
    columns = []
    for i, c in enumerate(table_cfg.columns):
        keys = c.get("keys") or ([c.referenced_by] if c.get("referenced_by") else None)
        if "label" not in c or not keys:
            raise InputError(f"report.controller_table.columns[{i}]", "label/keys",
                             "a label and a non-empty keys list (or referenced_by)", str(dict(c)))
        columns.append(TableColumn(str(c.label), str(c.get("unit", "")), tuple(str(k) for k in keys),
                                   str(c.referenced_by) if c.get("referenced_by") else None))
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


def controller_table(table_cfg, metrics: dict[str, dict], prefix: str = "metrics/") -> ControllerTable | None:
    """The table from ``metrics`` (file name -> JSON, as :func:`~pipeline.report.inputs.all_metrics` reads
    them), or None when its metrics file is absent. ``prefix``: the metrics folder as it begins the
    references of ``referenced_by`` columns (stripped to find the file in ``metrics``)."""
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
    columns = table_columns(table_cfg)
    rows = [(name, [" / ".join(_cell(entries[name], k, c, metrics, prefix) for k in c.keys) for c in columns])
            for name in order]
    return ControllerTable(section=str(table_cfg.section), source=source, columns=columns, rows=rows)
