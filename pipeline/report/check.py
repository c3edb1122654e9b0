"""Check a rendered report: every PNG under the plots folder is embedded, byte for byte, no section is missing,
and the side-by-side controller table and figures are complete.

    python -m pipeline.report.check [REPORT_HTML]      # default: report.output of params.yaml

With a controller comparison (``metrics/controllers.json`` of the ``controllers`` stage) the report must hold
the table with a row for every controller of that file and no missing cell, and every figure the file lists
must exist and be embedded. Exits with status 1 and a list of problems otherwise (used by the CI pipeline job).
"""

from __future__ import annotations

import base64
import json
import sys
from html.parser import HTMLParser
from pathlib import Path

from pipeline.io.headline import summaries_dir
from pipeline.report.controller_table import MISSING
from pipeline.report.html import TABLE_ID

DATA_URI_PREFIX = "data:image/png;base64,"
CONTROLLERS_METRICS = "controllers.json"


class ReportParser(HTMLParser):
    """Collects the embedded images (plots-relative path -> ``src``), the text of each section (by h2 id) and
    the cells of the controller table (controller name -> cell texts)."""

    def __init__(self):
        super().__init__()
        self.images: dict[str, str] = {}
        self.section_text: dict[str, str] = {}
        self.controller_rows: dict[str, list[str]] | None = None   # None: no controller table
        self._section = None
        self._row = None
        self._cell = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img" and "data-source" in attrs:
            self.images[attrs["data-source"]] = attrs.get("src", "")
        if tag == "h2":
            self._section = attrs.get("id")
            self.section_text[self._section] = ""
        if tag == "table" and attrs.get("id") == TABLE_ID:
            self.controller_rows = {}
        if tag == "tr" and "data-controller" in attrs and self.controller_rows is not None:
            self._row = attrs["data-controller"]
            self.controller_rows[self._row] = []
        if tag == "td" and self._row is not None:
            self._cell = ""

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.controller_rows[self._row].append(self._cell)
            self._cell = None
        if tag == "tr":
            self._row = None

    def handle_data(self, data):
        if self._section is not None:
            self.section_text[self._section] += data
        if self._cell is not None:
            self._cell += data


def parse_report(html_text: str) -> ReportParser:
    parser = ReportParser()
    parser.feed(html_text)
    return parser


def controller_problems(parser: ReportParser, plots_root: Path, metrics_root: Path) -> list[str]:
    """The controller comparison of ``metrics_root/controllers.json`` against the report: every controller has
    a table row without missing cells, every listed figure exists and is embedded."""
    path = Path(metrics_root) / CONTROLLERS_METRICS
    if not path.exists():
        return []
    payload = json.loads(path.read_text())
    problems = []
    rows = parser.controller_rows
    if rows is None:
        problems.append(f"no controller table (id {TABLE_ID}) although metrics/{CONTROLLERS_METRICS} exists")
    else:
        for name in payload.get("controllers", {}):
            if name not in rows:
                problems.append(f"controller table has no row for '{name}' (metrics/{CONTROLLERS_METRICS})")
            elif MISSING in " ".join(rows[name]).split():
                problems.append(f"controller table row '{name}' has missing values")
    for figure in payload.get("figures", []):
        if not (Path(plots_root) / figure).exists():
            problems.append(f"missing figure: plots/{figure} (listed in metrics/{CONTROLLERS_METRICS})")
        elif figure not in parser.images:
            problems.append(f"not embedded: plots/{figure} (listed in metrics/{CONTROLLERS_METRICS})")
    return problems


def report_problems(html_text: str, plots_root: Path, metrics_root: Path | None = None) -> list[str]:
    """What is wrong with a report: figures on disk that are not embedded (or differ) or have no caption, sections
    marked missing,
    and (with ``metrics_root``) an incomplete controller comparison (:func:`controller_problems`)."""
    from pipeline.report.captions import caption

    parser = parse_report(html_text)
    problems = []
    for png in sorted(Path(plots_root).rglob("*.png")):
        name = str(png.relative_to(plots_root))
        src = parser.images.get(name)
        if caption(name) is None:
            problems.append(f"no caption for plots/{name} (pipeline/report/captions.py)")
        if src is None:
            problems.append(f"not embedded: plots/{name}")
        elif not src.startswith(DATA_URI_PREFIX) or base64.b64decode(src[len(DATA_URI_PREFIX):]) != png.read_bytes():
            problems.append(f"embedded image differs from plots/{name}")
    for section, text in parser.section_text.items():
        if "Missing:" in text:
            problems.append(f"section '{section}' reports missing inputs")
    if metrics_root is not None:
        problems += controller_problems(parser, plots_root, metrics_root)
    return problems


def main(argv: list[str] | None = None) -> int:
    from pipeline.config import REPO_ROOT, load_params

    argv = sys.argv[1:] if argv is None else argv
    cfg = load_params()
    report = Path(argv[0]) if argv else REPO_ROOT / cfg.report.output
    problems = report_problems(report.read_text(), REPO_ROOT / cfg.paths.plots, summaries_dir(REPO_ROOT / cfg.paths.metrics))
    for p in problems:
        print(f"report check: {p}", file=sys.stderr)
    n_figures = len(parse_report(report.read_text()).images)
    print(f"report check: {report}: {n_figures} figures embedded, {len(problems)} problems", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
