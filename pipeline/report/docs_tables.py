"""Tables in the docs generated from the committed metrics, so that the numbers the docs quote cannot drift.

A block in a Markdown file::

    <!-- generated: verify-headline -->
    ... (written by this module) ...
    <!-- end generated -->

is the table :data:`TABLES` ``[name]`` rendered from ``metrics/*.json``. ``tests/test_docs.py`` fails when a block
differs both from what the committed metrics give (``HEAD`` of the git checkout) and from what the metrics in
the working tree give: a user's own ``dvc repro`` (other wall times, another machine) does not make the tests
fail, and a developer who regenerated the blocks from new metrics passes before committing both. After a
``dvc repro`` that changed the metrics to be committed, regenerate with::

    python -m pipeline.report.docs_tables            # rewrite the blocks of README.md and docs/*.md
    python -m pipeline.report.docs_tables --check    # exit status 1 if a block is stale

Keys are templates of :mod:`pipeline.io.metric_keys` (``{ref}``, ``{U}``, ...), filled with the run's reference
frequency (``reference_frequency_hz`` of the metrics) and the airspeeds of ``params.yaml``.
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from pipeline.config import PARAMS_FILE, REPO_ROOT, load_settings
from pipeline.io.errors import InputError
from pipeline.io.metric_keys import RENAMED, KeyContext, expand, expand_per_airspeed
from pipeline.report.controller_table import controller_table
from pipeline.report.inputs import all_metrics, key_context, parse_metrics
from pipeline.settings import FlowConfig, ReportConfig

BLOCK = re.compile(r"(<!-- generated: ([\w-]+) -->\n)(.*?)(<!-- end generated -->)", re.S)


@dataclass(frozen=True)
class Row:
    label: str        # template
    file: str         # metrics file
    keys: tuple[str, ...]   # templates; several are shown joined by " / "; {U} gives one per airspeed
    unit: str = ""
    digits: int = 1


TABLES: dict[str, tuple[Row, ...]] = {   # headline keys only (metric_keys.HEADLINE): the committed metrics hold no others
    "model-calibration": (
        Row("first bending frequency, gust -> WRBM, {U_design_ms} m/s", "model.json", ("first_bending_hz",), "Hz", 2),
        Row("reference frequency (harmonic-gust test point)", "model.json", ("reference_frequency_hz",), "Hz", 1),
        Row("open-loop peak-to-peak WRBM at {ref_hz} Hz, 1 / 2 gust generators", "model.json",
            ("wrbm_p2p_open_nm_{ref}_1gen", "wrbm_p2p_open_nm_{ref}_2gen"), "N m", 1),
        Row("flutter / divergence in the analysed range", "model.json", ("flutter_status", "divergence_status")),
        Row("states of the ASE model", "model.json", ("n_states",), "", 0),
    ),
    "verify-headline": (
        Row("WRBM reduction at {ref_hz} Hz, nonlinear plant, 1 / 2 generators", "verify.json",
            ("wrbm_reduction_pct_{ref}_1gen", "wrbm_reduction_pct_{ref}_2gen"), "%", 1),
        Row("training metric (linear model, flap4)", "train_flap4.json", ("wrbm_reduction_pct_{ref}",), "%", 1),
        Row("max chirp attenuation, {airspeeds_ms} m/s", "verify.json", ("chirp_max_attenuation_db_{U}",), "dB", 1),
        Row("max chirp amplification, {airspeeds_ms} m/s", "verify.json", ("chirp_max_amplification_db_{U}",),
            "dB", 1),
        Row("gain / phase margin, {U_design_ms} m/s", "verify.json", ("gain_margin_db", "phase_margin_deg"),
            "dB / deg", 1),
        Row("calm air: flap std, nonlinear plant", "verify.json", ("calm_air_flap_std_deg_nonlinear",), "deg", 2),
        Row("sequential activation: largest switching overshoot", "verify.json",
            ("sequential_max_switch_overshoot_pct",), "%", 1),
        Row("rate-limit injection: WRBM change", "verify.json", ("rate_limit_wrbm_increase_pct",), "%", 1),
    ),
}
CONTROLLER_TABLES = {"controllers-table"}   # the report's controller table (conf/report: controller_table)


MISSING = object()


def _lookup(payload: dict, key: str):
    """The value at a dotted ``key`` of one metrics file (:data:`MISSING` where absent); a key of
    :data:`RENAMED` is also found under its old name (metrics of a run made before the renaming)."""
    old = {new: old for table in RENAMED.values() for old, new in table.items()}
    for candidate in (key, old.get(key)):
        node = payload
        for part in (candidate or "").split("."):
            node = node.get(part, MISSING) if isinstance(node, dict) else MISSING
        if candidate and node is not MISSING:
            return node
    return MISSING


def _cell(value, digits: int) -> str:
    if value is MISSING:
        return "missing"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return f"{value:.{digits}f}" if math.isfinite(value) else str(value)
    return str(value)


def render_rows(rows: tuple[Row, ...], metrics: dict[str, dict], context: KeyContext) -> str:
    lines = ["| quantity | value | unit | metrics file |", "|---|---|---|---|"]
    for row in rows:
        keys = expand_per_airspeed(list(row.keys), context, f"docs table row {row.label!r}")
        payload = metrics.get(row.file, {})
        values = " / ".join(_cell(_lookup(payload, k), row.digits) for k in keys)
        lines.append(f"| {expand(row.label, context)} | {values} | {row.unit} | `{row.file}` |")
    return "\n".join(lines)


def render_controllers(report: ReportConfig, metrics: dict[str, dict], context: KeyContext) -> str:
    """The controller comparison table (``report.controller_table`` of the typed ``report`` group) as Markdown."""
    table = controller_table(report.controller_table, metrics, context)
    if table is None:
        return "(no `metrics/controllers.json`)"
    head = ["controller"] + [f"{c.label} [{c.unit}]" if c.unit else c.label for c in table.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join([f"`{name}`"] + cells) + " |" for name, cells in table.rows]
    return "\n".join(lines)


@dataclass(frozen=True)
class DocsSettings:
    """What the generated blocks read of the config: the typed ``flow`` and ``report`` groups and the metrics
    folder (``paths.metrics``)."""

    flow: FlowConfig
    report: ReportConfig
    metrics_dir: str


def load_docs_settings(params_file: Path = PARAMS_FILE) -> DocsSettings:
    """The :class:`DocsSettings` of a composed ``params.yaml`` (validated by :func:`pipeline.config.load_settings`)."""
    root = load_settings(params_file)
    return DocsSettings(root.flow, root.report, str(root.paths.metrics))


def render(name: str, settings: DocsSettings, metrics: dict[str, dict]) -> str:
    """The text of block ``name`` (ending in a newline)."""
    context = key_context(settings.flow, metrics, settings.metrics_dir)
    if name in TABLES:
        body = render_rows(TABLES[name], metrics, context)
    elif name in CONTROLLER_TABLES:
        body = render_controllers(settings.report, metrics, context)
    else:
        raise InputError("docs", f"<!-- generated: {name} -->", f"one of {sorted(TABLES) + sorted(CONTROLLER_TABLES)}",
                         repr(name))
    return (f"{body}\n\n*Generated from `metrics/` by `python -m pipeline.report.docs_tables` "
            f"(reference frequency {context.reference_hz:g} Hz); `tests/test_docs.py` keeps it current.*\n")


def documents(root: Path = REPO_ROOT) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def regenerate(text: str, settings: DocsSettings, metrics: dict[str, dict]) -> str:
    """``text`` with every generated block rendered anew from ``metrics``."""
    return BLOCK.sub(lambda m: m.group(1) + render(m.group(2), settings, metrics) + m.group(4), text)


def committed_metrics(root: Path, metrics_root: Path) -> dict[str, dict] | None:
    """The metrics files of ``metrics_root`` as committed at ``HEAD`` of the git checkout ``root``, keyed like
    :func:`~pipeline.report.inputs.all_metrics`; ``None`` outside a git checkout or where none is committed."""
    folder = Path(metrics_root).resolve().relative_to(Path(root).resolve()).as_posix()
    listed = subprocess.run(["git", "-C", str(root), "ls-tree", "-r", "--name-only", "HEAD", "--", folder],
                            capture_output=True, text=True)
    if listed.returncode != 0:
        return None
    found = {}
    for path in listed.stdout.splitlines():
        name = path[len(folder) + 1:]
        if not name.endswith(".json") or name.count("/") > (1 if name.startswith("timings/") else 0):
            continue
        # ls-tree names paths relative to root; "HEAD:./<path>" reads them relative to it too (root may be a
        # folder below the repository's top)
        shown = subprocess.run(["git", "-C", str(root), "show", f"HEAD:./{path}"], capture_output=True, text=True)
        found[name] = parse_metrics(shown.stdout, f"HEAD:{path}")
    return found or None


def stale_blocks(root: Path = REPO_ROOT, params_file: Path = PARAMS_FILE) -> list[str]:
    """``"<file>: <block>"`` for every generated block that differs both from the metrics of the working tree
    and from the committed ones (see the module's docstring)."""
    settings = load_docs_settings(params_file)
    metrics_root = root / settings.metrics_dir
    candidates = [all_metrics(metrics_root)]
    committed = committed_metrics(root, metrics_root)
    if committed is not None and committed != candidates[0]:
        candidates.append(committed)
    stale = []
    for doc in documents(root):
        for m in BLOCK.finditer(doc.read_text()):
            if all(m.group(3) != render(m.group(2), settings, metrics) for metrics in candidates):
                stale.append(f"{doc.relative_to(root)}: {m.group(2)}")
    return stale


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only report stale blocks (exit status 1)")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_blocks()
        for s in stale:
            print(f"stale generated block: {s}", file=sys.stderr)
        sys.exit(1 if stale else 0)
    settings = load_docs_settings()
    metrics = all_metrics(REPO_ROOT / settings.metrics_dir)
    for doc in documents():
        text = doc.read_text()
        new = regenerate(text, settings, metrics)
        if new != text:
            doc.write_text(new)
            print(f"rewrote {doc.relative_to(REPO_ROOT)}")


if __name__ == "__main__":
    main()
