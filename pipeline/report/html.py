"""Rendering of the report as one self-contained HTML page (figures as base64 ``data:`` URIs, inline CSS).

A Jinja2 template (``templates/report.html.j2``, autoescaped) from the collected content; every value from a
file is HTML-escaped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pipeline.report.controller_table import ControllerTable
from pipeline.report.findings import Finding
from pipeline.report.headline import HeadlineRow
from pipeline.report.inputs import Section
from pipeline.report.timings import StageTiming

CSS = """
body { font-family: system-ui, sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
table { border-collapse: collapse; margin: .5em 0 1em; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .85em; color: #333; } .source { color: #777; font-family: monospace; } .missing { color: #a00; } .paper { color: #555; }
pre { background: #f7f7f7; padding: .8em; overflow-x: auto; font-size: .8em; }
.wide { overflow-x: auto; } #controller-table { font-size: .75em; }
"""


@dataclass(frozen=True)
class ReportContent:
    title: str
    created: str                       # ISO time stamp
    sections: list[Section]
    headline: list[HeadlineRow]
    timings: list[StageTiming]
    params_yaml: str
    environment: dict
    controller_table: ControllerTable | None = None   # rendered at the top of its section
    findings: list[Finding] = field(default_factory=list)  # the paper's findings checked on this run
    baseline_comparison: tuple | None = None  # (baseline name, SAC rows, baseline rows) of the controllers stage
    profile: str = "default"           # the composition of conf/ the run used (pipeline.config.profile_of)
    profile_changes: list[str] = field(default_factory=list)   # keys where params.yaml differs from it
    config_hash: str = ""              # pipeline.config.config_hash of params.yaml


def format_number(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.4g}"
    return str(value)


def flatten_scalars(payload: dict, prefix: str = "", max_list: int = 16) -> list[tuple[str, str]]:
    """``(dotted key, text)`` of the scalars and short numeric lists of a metrics JSON (for a summary table)."""
    items = []
    for key, value in payload.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            items.extend(flatten_scalars(value, name + ".", max_list))
        elif isinstance(value, list):
            if len(value) <= max_list and all(isinstance(v, (int, float, str)) for v in value):
                items.append((name, ", ".join(format_number(v) for v in value)))
        elif value is None or isinstance(value, (int, float, str, bool)):
            items.append((name, format_number(value) if value is not None else "null"))
    return items


TABLE_ID = "controller-table"
def _verdict(value) -> str:
    """A finding's verdict as shown: the three-valued text of :mod:`pipeline.report.findings`, or "not measured"."""
    return "not measured" if value is None else {True: "yes", False: "no"}.get(value, str(value))


def _caption_text(figure) -> str:
    """What a figure shows and the paper's figure (:mod:`pipeline.report.captions`), for caption and alt text."""
    from pipeline.report.captions import caption

    entry = caption(str(figure.path))
    return entry.html_text() if entry else "(no caption for this figure yet)"


def _environment():
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    env = Environment(loader=PackageLoader("pipeline.report", "templates"), autoescape=select_autoescape(["j2"]),
                      undefined=StrictUndefined, keep_trailing_newline=True)
    env.globals.update(caption_of=_caption_text, flatten_scalars=flatten_scalars, number=format_number,
                       verdict=_verdict, zip=zip, table_id=TABLE_ID, css=CSS)
    return env


def render(content: ReportContent) -> str:
    """The report page (``templates/report.html.j2``, Jinja2 with autoescaping: every value from a file is
    escaped). Each controller-table row carries ``data-controller`` and each figure ``data-source``, what
    :mod:`pipeline.report.check` looks for."""
    template = _environment().get_template("report.html.j2")
    return template.render(content=content, git=content.environment.get("git", {}),
                           missing_titles=[s.spec.title for s in content.sections if s.missing])
