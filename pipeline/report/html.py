"""Rendering of the report as one self-contained HTML page (figures as base64 ``data:`` URIs, inline CSS).

Pure functions from the collected content to text; every value from a file is HTML-escaped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from html import escape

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
figcaption { font-size: .85em; color: #555; } .missing { color: #a00; } .paper { color: #555; }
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


def figure_html(section: Section) -> str:
    parts = []
    for fig in section.figures:
        name = escape(str(fig.path))
        parts.append(f'<figure><img src="data:image/png;base64,{fig.base64}" alt="{name}" '
                     f'data-source="{name}"><figcaption>plots/{name}</figcaption></figure>')
    return "\n".join(parts)


def metrics_html(section: Section) -> str:
    parts = []
    for file_name, payload in section.metrics.items():
        rows = "".join(f"<tr><td>{escape(k)}</td><td class=num>{escape(v)}</td></tr>"
                       for k, v in flatten_scalars(payload))
        parts.append(f"<details><summary>metrics/{escape(file_name)}</summary>"
                     f"<table><tr><th>key</th><th>value</th></tr>{rows}</table></details>")
    return "\n".join(parts)


TABLE_ID = "controller-table"


def controller_table_html(table: ControllerTable) -> str:
    """The side-by-side table; each row carries ``data-controller`` (what ``pipeline.report.check`` looks for)."""
    head = "".join(f"<th>{escape(c.label)}{f' [{escape(c.unit)}]' if c.unit else ''}</th>" for c in table.columns)
    rows = "".join(f'<tr data-controller="{escape(name)}"><td>{escape(name)}</td>'
                   + "".join(f"<td class=num>{escape(cell)}</td>" for cell in cells) + "</tr>"
                   for name, cells in table.rows)
    return (f"<p>Every controller on the same scenarios with the same seeds, from <code>metrics/"
            f"{escape(table.source)}</code>.</p>"
            f'<div class="wide"><table id="{TABLE_ID}"><tr><th>controller</th>{head}</tr>{rows}</table></div>')


def section_html(section: Section, table: ControllerTable | None = None) -> str:
    spec = section.spec
    paper = f' <span class="paper">(paper: {escape(spec.paper)})</span>' if spec.paper else ""
    head = f'<h2 id="{escape(spec.key)}">{escape(spec.title)}{paper}</h2>'
    if section.missing:
        return (f'{head}<p class="missing">Missing: no figures under plots/{escape(spec.plots)} and no metrics '
                f'{escape(", ".join(spec.metrics) or "(none configured)")} — this part of the pipeline has not '
                "produced output.</p>")
    notes = []
    if not section.figures:
        notes.append(f'<p class="missing">Missing: no figures under plots/{escape(spec.plots)}.</p>')
    if spec.metrics and not section.metrics:
        notes.append(f'<p class="missing">Missing: no metrics files {escape(", ".join(spec.metrics))}.</p>')
    table_html = controller_table_html(table) if table is not None and table.section == spec.key else ""
    return "\n".join([head, *notes, table_html, metrics_html(section), figure_html(section)])


def headline_html(rows: list[HeadlineRow]) -> str:
    body = []
    for row in rows:
        span = max(1, len(row.values))
        first = (f'<td rowspan={span}>{escape(row.quantity)}</td>'
                 f'<td rowspan={span} class=num>{escape(row.paper)}</td>')
        for i, v in enumerate(row.values):
            value = (f"{format_number(v.value)} {escape(row.unit)}" if v.value is not None
                     else '<span class="missing">missing</span>')
            check = {True: "within", False: "outside", None: ""}[v.in_paper_range]
            cells = (f"<td>{escape(v.label)}</td><td class=num>{value}</td><td>{check}</td>"
                     f"<td><code>{escape(v.metric)}</code></td>")
            body.append(f"<tr>{first if i == 0 else ''}{cells}</tr>")
    return ("<table><tr><th>quantity</th><th>paper (published)</th><th>this run</th><th>value</th>"
            "<th>paper range</th><th>metrics source</th></tr>" + "".join(body) + "</table>")


def findings_html(rows: list[Finding]) -> str:
    verdict = {True: "agrees", False: '<span class="missing">does not agree</span>',
               None: '<span class="missing">not measured</span>'}
    body = "".join(f"<tr><td>{escape(r.key)}</td><td>{escape(r.finding)}</td><td>{escape(r.paper)}</td>"
                   f"<td>{escape(r.this_run)}</td><td>{verdict[r.agrees]}</td></tr>" for r in rows)
    return ("<table><tr><th></th><th>paper finding / requirement</th><th>paper</th><th>this run</th>"
            "<th>agrees</th></tr>" + body + "</table>")


def baseline_comparison_html(comparison: tuple | None) -> str:
    if not comparison or comparison[0] is None:
        return "<p class=missing>No baseline stable at every airspeed to compare with.</p>"
    name, sac, base = comparison
    verdict = {True: "yes", False: "no", None: "not measured"}
    body = "".join(f"<tr><td>{escape(s.key)}</td><td>{escape(s.this_run)}</td><td>{verdict[s.agrees]}</td>"
                   f"<td>{escape(b.this_run)}</td><td>{verdict[b.agrees]}</td></tr>" for s, b in zip(sac, base))
    return (f"<table><tr><th></th><th>SAC policy</th><th>agrees</th><th>best baseline ({escape(name)})</th>"
            "<th>agrees</th></tr>" + body + "</table>")


def timings_html(timings: list[StageTiming]) -> str:
    rows = []
    for t in timings:
        value = format_number(t.wall_s) if t.wall_s is not None else '<span class="missing">not recorded</span>'
        rows.append(f"<tr><td>{escape(t.stage)}</td><td class=num>{value}</td><td>{escape(t.note)}</td>"
                    f"<td><code>{escape(t.source or '')}</code></td></tr>")
    return ("<table><tr><th>stage</th><th>wall time [s]</th><th>covers</th><th>source</th></tr>"
            + "".join(rows) + "</table>")


def render(content: ReportContent) -> str:
    env = content.environment
    git = env.get("git", {})
    commit = escape(str(git.get("commit") or "unknown")) + (" (with uncommitted changes)" if git.get("dirty") else "")
    missing = [s.spec.title for s in content.sections if s.missing]
    toc = "".join(f'<li><a href="#{escape(s.spec.key)}">{escape(s.spec.title)}</a>'
                  f'{" — missing" if s.missing else ""}</li>' for s in content.sections)
    versions = "".join(f"<tr><td>{escape(k)}</td><td>{escape(v)}</td></tr>" for k, v in env["versions"].items())
    missing_html = ("<p class=missing>Missing parts: " + escape("; ".join(missing)) + "</p>") if missing else ""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{escape(content.title)}</title>
<style>{CSS}</style></head><body>
<h1>{escape(content.title)}</h1>
<p>Created {escape(content.created)} from commit <code>{commit}</code>.</p>
{missing_html}
<ul><li><a href="#headline">Headline metrics and the paper's values</a></li>
<li><a href="#findings">The paper's findings on this run</a></li>{toc}
<li><a href="#timings">Stage wall times</a></li><li><a href="#config">Configuration and versions</a></li></ul>
<h2 id="headline">Headline metrics and the paper's values</h2>
<p>The paper column quotes the values published in the paper; the other columns are this run's numbers,
read from <code>metrics/*.json</code>.</p>
{headline_html(content.headline)}
<h2 id="findings">The paper's findings on this run</h2>
<p>Each closed-loop finding of the paper (P1-P6) and each deployment check, on the nonlinear
implementation-aware plant with sensor noise (rules in <code>pipeline/report/findings.py</code>).</p>
{findings_html(content.findings)}
<p>The same checks for the SAC policy and for the best model-based baseline of the same actuator set (largest
nonlinear-plant reduction among the baselines stable at every airspeed), on the same scenarios and noise seeds
(the <code>controllers</code> stage).</p>
{baseline_comparison_html(content.baseline_comparison)}
{"".join(section_html(s, content.controller_table) for s in content.sections)}
<h2 id="timings">Stage wall times</h2>
<p>As recorded by the stage runner in <code>metrics/timings/&lt;stage&gt;.json</code> (collected in
<code>metrics/timings/pipeline.json</code>); wall times are not results, so they are not DVC metrics.</p>
{timings_html(content.timings)}
<h2 id="config">Configuration and versions</h2>
<table><tr><th>component</th><th>version</th></tr>{versions}
<tr><td>platform</td><td>{escape(env.get("platform", ""))}</td></tr></table>
<details><summary>params.yaml (the composed configuration of this run)</summary>
<pre>{escape(content.params_yaml)}</pre></details>
</body></html>
"""
