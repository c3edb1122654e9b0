"""DVC metrics are headline numbers: no key DVC reserves, the per-controller detail in data files."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from pipeline.config import compose_config
from pipeline.io.headline import select


def _keys(value, prefix=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield f"{prefix}{k}"
            yield from _keys(v, f"{prefix}{k}.")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _keys(v, f"{prefix}{i}.")


def test_identification_metrics_have_no_key_named_error():
    """DVC reserves "error" in metrics files (`dvc metrics show` then says it failed to load them)."""
    from pipeline.actuators.identify_outputs import METRIC_PARAMETERS, accuracy_metrics

    params = {key: 0.01 for _, key, _, _ in METRIC_PARAMETERS}
    result = SimpleNamespace(params=params, diagnostics={"frf_delay_s": 0.005, "hall_gain": 1.0})
    truth = {key: 0.011 for key in params} | {"hall_gain": 1.0}
    metrics = accuracy_metrics(result, truth, compose_config().identify.acceptance)
    names = {k.rsplit(".", 1)[-1] for k in _keys(metrics)}
    assert "error" not in names
    assert abs(metrics["dead_time_s"]["identified_minus_true"] + 0.001) < 1e-12


def _leaves(value) -> int:
    """Columns of `dvc metrics show`: one per leaf of the nested mappings (a list is one value)."""
    return sum(_leaves(v) for v in value.values()) if isinstance(value, dict) else 1


def test_the_committed_metrics_files_are_terminal_sized():
    """Headline numbers only (metric_keys.HEADLINE): <= 150 keys over every DVC metrics file, and each file is
    exactly the headline of itself (nothing outside the list slipped in)."""
    import json

    from pipeline.config import REPO_ROOT
    from pipeline.io.headline import headline

    files = sorted((REPO_ROOT / "metrics").glob("*.json"))
    payloads = {f.name: json.loads(f.read_text()) for f in files}
    assert sum(_leaves(p) for p in payloads.values()) <= 150
    assert sum(len(json.dumps(p)) for p in payloads.values()) <= 20_000
    for name, payload in payloads.items():
        assert headline(name, payload) == payload, name


def test_every_key_the_docs_tables_and_the_sweep_read_is_a_headline_key():
    """The README/docs tables are generated from the committed metrics files, and a sweep ranks its jobs by the
    training's reference reduction: those keys must survive the cut."""
    from pipeline.io.headline import headline
    from pipeline.io.metric_keys import KeyContext, expand_per_airspeed, wrbm_reduction
    from pipeline.report.docs_tables import TABLES

    cfg = compose_config()
    context = KeyContext(8.6, tuple(cfg.flow.airspeeds_ms), float(cfg.flow.airspeed_ms))
    needed: dict[str, set[str]] = {"train_flap4.json": {wrbm_reduction(8.6)}}
    for rows in TABLES.values():
        for row in rows:
            needed.setdefault(row.file, set()).update(expand_per_airspeed(list(row.keys), context))
    for file, keys in needed.items():
        summary: dict = {"some_detail_nobody_reads": 1.0}
        for key in keys:
            node = summary
            *parents, leaf = key.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = 1.0
        kept = headline(file, summary)
        assert "some_detail_nobody_reads" not in kept, file
        for key in keys:
            node = kept
            for part in key.split("."):
                assert isinstance(node, dict) and part in node, (file, key)
                node = node[part]


def test_select_keeps_the_named_paths():
    summary = {"controllers": {"a": {"x_30ms": 1, "x_40ms": 2, "y": 3, "design": {"wall_time_s": 4, "n": 5},
                                     "linear": [{"airspeed_ms": 30, "z": 1}, {"airspeed_ms": 40, "z": 2}]}}}
    spec = {"controllers": {"*": {r"x_\w+ms": True, "design": ["wall_time_s"], "linear": {"*": ["airspeed_ms"]}}}}
    assert select(summary, spec) == {"controllers": {"a": {"x_30ms": 1, "x_40ms": 2, "design": {"wall_time_s": 4},
                                                           "linear": [{"airspeed_ms": 30}, {"airspeed_ms": 40}]}}}


# ---- per-airspeed tables for `dvc plots` -------------------------------------------------------------------

def _plots_project(root):
    """``dvc.yaml``, ``params.yaml`` and the plot templates of this checkout in ``root``, a DVC project without
    git of its own, so that ``dvc plots show`` there reads only the tables a test writes."""
    import shutil

    from pipeline.config import REPO_ROOT

    (root / ".dvc").mkdir(parents=True)
    (root / ".dvc" / "config").write_text("")
    shutil.copytree(REPO_ROOT / ".dvc" / "plots", root / ".dvc" / "plots")
    for name in ("dvc.yaml", "params.yaml"):
        shutil.copy(REPO_ROOT / name, root / name)
    return root


def _committed(name: str) -> dict:
    """A summary of the default run at commit d2ea79d (tests/data/<stem>_summary_d2ea79d.json: the metrics files
    as they were before the headline cut moved the per-controller numbers to metrics/summaries/, not in git)."""
    import json
    from pathlib import Path

    return json.loads((Path(__file__).parent / "data" / f"{name[:-5]}_summary_d2ea79d.json").read_text())


def test_dvc_plots_draw_the_per_airspeed_table_of_the_committed_run(tmp_path):
    """The controllers stage's writer on the committed headline metrics/controllers.json, then `dvc plots show
    --json`: every plot over data/controllers/per_airspeed.csv renders with one point per controller and
    airspeed, coloured by controller, and its numbers are the metrics' (the full summary's linear_* columns
    are empty in a headline: that plot has only empty cells here; tests/test_controllers_stage.py fills it)."""
    import json
    import subprocess
    import sys

    import yaml

    from pipeline.comparison.stage import write_tables

    root = _plots_project(tmp_path / "project")
    summary = _committed("controllers.json")
    write_tables(summary, root / "data" / "controllers")
    shown = subprocess.run([sys.executable, "-m", "dvc", "plots", "show", "--json"], cwd=root, check=True,
                           capture_output=True, text=True, env={**__import__("os").environ,
                                                                "DVC_NO_ANALYTICS": "1"})
    result = json.loads(shown.stdout)
    assert not [e for e in result.get("errors", []) if e["source"].startswith("data/controllers/")]
    declared = [(name, spec) for entry in yaml.safe_load((root / "dvc.yaml").read_text())["plots"]
                for name, spec in entry.items() if "data/controllers/per_airspeed.csv" in spec["y"]]
    assert len(declared) >= 4
    names, speeds = summary["controller_order"], summary["airspeeds_ms"]
    for name, spec in declared:
        y = spec["y"]["data/controllers/per_airspeed.csv"]
        content = result["data"][name][0]["content"]
        values = content["data"]["values"]
        assert [(v["controller"], float(v["airspeed_ms"])) for v in values] == [(n, u) for n in names for u in speeds]
        assert content["encoding"]["y"]["field"] == y and content["encoding"]["color"]["field"] == "controller"
        assert content["encoding"]["x"]["title"] == "airspeed [m/s]"
        for v in values:
            expected = summary["controllers"][v["controller"]].get(f"{y}_{float(v['airspeed_ms']):g}ms")
            assert (v[y] == "") if expected is None else (float(v[y]) == expected), (name, v)
    plotted = {spec["y"]["data/controllers/per_airspeed.csv"] for _, spec in declared}
    assert {"gain_margin_db", "phase_margin_deg", "chirp_max_attenuation_db",
            "linear_wrbm_reduction_pct_at_reference"} <= plotted


def test_baseline_tables_hold_the_linear_checks_per_airspeed_and_channel():
    """linear_checks.csv / margins.csv of the baselines stage: from the committed headline (no margins there)
    and from a full entry."""
    from pipeline.baselines.__main__ import linear_tables
    from pipeline.baselines.evaluation import EVALUATION_COLUMNS

    entries = _committed("baselines.json")["controllers"]
    tables = linear_tables(entries)
    columns, rows = tables["linear_checks.csv"]
    assert columns == ["controller", "family", "actuator_set", *EVALUATION_COLUMNS]
    assert len(rows) == sum(len(e["linear"]) for e in entries.values()) and tables["margins.csv"][1] == []
    by_key = {(r[0], r[columns.index("airspeed_ms")]): dict(zip(columns, r)) for r in rows}
    damper = by_key[("damper_flap4", 50.0)]
    expected = next(x for x in entries["damper_flap4"]["linear"] if x["airspeed_ms"] == 50.0)
    assert damper["wrbm_reduction_pct_at_reference"] == expected["wrbm_reduction_pct_at_reference"]
    assert damper["spectral_radius"] is None                    # not in the headline: an empty cell

    full = {"family": "damper", "actuator_set": "flaps34",
            "linear": [{"airspeed_ms": u, "stable": True, "first_mode_closed_loop": {"damping_ratio": 0.1 * u},
                        "margins_at_plant_input": {c: {"gain_margin_db": u, "gain_margin_freq_hz": 9.0,
                                                       "phase_margin_deg": None, "phase_margin_freq_hz": None}
                                                   for c in ("flap3_cmd", "flap4_cmd")}} for u in (30.0, 50.0)]}
    tables = linear_tables({"d": full})
    columns, rows = tables["linear_checks.csv"]
    assert [r[columns.index("first_mode_closed_loop_damping_ratio")] for r in rows] == [3.0, 5.0]
    columns, rows = tables["margins.csv"]
    assert [(r[3], r[4], r[5], r[7]) for r in rows] == [(30.0, "flap3_cmd", 30.0, None), (30.0, "flap4_cmd", 30.0, None),
                                                        (50.0, "flap3_cmd", 50.0, None), (50.0, "flap4_cmd", 50.0, None)]


def test_csv_cells_read_back_to_the_same_numbers():
    import csv
    import io

    import numpy as np

    from pipeline.io.atomic import csv_text

    values = [0.1 + 0.2, np.float64(1 / 3), np.int64(7), True, None, float("nan"), np.inf, "flap4"]
    (row,) = list(csv.reader(io.StringIO(csv_text(["a"] * len(values), [values]))))[1:]
    assert row == [repr(0.1 + 0.2), repr(1 / 3), "7", "true", "", "", "", "flap4"]
    assert float(row[0]) == 0.1 + 0.2 and float(row[1]) == 1 / 3


def test_dvc_plots_show_writes_a_page_that_needs_no_network(tmp_path):
    """.dvc/config names the offline template (.dvc/plots_offline.html): `dvc plots show` writes a page with vega,
    vega-lite and vega-embed inline and no script from elsewhere (CI renders it in headless Chromium)."""
    import re
    import shutil
    import subprocess
    import sys

    from pipeline.comparison.stage import write_tables
    from pipeline.config import REPO_ROOT

    root = _plots_project(tmp_path / "project")
    shutil.copy(REPO_ROOT / ".dvc" / "config", root / ".dvc" / "config")
    shutil.copy(REPO_ROOT / ".dvc" / "plots_offline.html", root / ".dvc" / "plots_offline.html")
    write_tables(_committed("controllers.json"), root / "data" / "controllers")
    subprocess.run([sys.executable, "-m", "dvc", "plots", "show"], cwd=root, check=True, capture_output=True,
                   env={**__import__("os").environ, "DVC_NO_ANALYTICS": "1"})
    page = (root / "dvc_plots" / "index.html").read_text()
    assert not re.search(r"<script[^>]*\bsrc=", page)                 # nothing fetched
    assert "cdn.jsdelivr" not in page
    assert page.count("vegaEmbed('#") >= 5                            # the per-airspeed plots
    for library in ("vega 5.", "vega-lite 5.", "vega-embed 6."):
        assert f"/* {library}" in page


@pytest.mark.skipif(__import__("pipeline.report.browser", fromlist=["find_chromium"]).find_chromium() is None
                    and not __import__("os").environ.get("CI"), reason="no Chromium (apt-get install chromium)")
def test_the_plots_probe_counts_the_plots_of_the_page_and_reports_an_empty_one(tmp_path):
    """vega-embed replaces its container's children, the script that called it included: the probe takes the
    number of plots from the page's source, so a page whose plots all draw passes and one with an empty data
    table is reported (CI's `browser.py --dvc-plots`)."""
    import os
    import shutil
    import subprocess
    import sys

    from pipeline.comparison.stage import write_tables
    from pipeline.config import REPO_ROOT
    from pipeline.report.browser import check_in_browser, expected_plot_count

    import yaml

    root = _plots_project(tmp_path / "project")
    shutil.copy(REPO_ROOT / ".dvc" / "config", root / ".dvc" / "config")
    shutil.copy(REPO_ROOT / ".dvc" / "plots_offline.html", root / ".dvc" / "plots_offline.html")
    write_tables(_committed("controllers.json"), root / "data" / "controllers")
    # Only the plots of the tables written here (the others' files are absent in this project).
    dvc_yaml = yaml.safe_load((root / "dvc.yaml").read_text())
    dvc_yaml["plots"] = [p for p in dvc_yaml["plots"]
                         if all(f.startswith("data/controllers/") for f in next(iter(p.values()))["y"])]
    (root / "dvc.yaml").write_text(yaml.safe_dump(dvc_yaml, sort_keys=False))
    env = {**os.environ, "DVC_NO_ANALYTICS": "1"}
    subprocess.run([sys.executable, "-m", "dvc", "plots", "show"], cwd=root, check=True, capture_output=True, env=env)
    page = root / "dvc_plots" / "index.html"
    n_plots = expected_plot_count(page)
    assert n_plots >= 5
    value = check_in_browser(page, tmp_path / "plots.png", probe="plots")
    assert value["plots"] == n_plots and value["drawn"] == n_plots and value["vega"], value
    assert not value["console_errors"]

    # One table emptied (header only): that plot draws no mark, and the probe counts it as not drawn.
    table = root / "data" / "controllers" / "per_airspeed.csv"
    table.write_text(table.read_text().splitlines()[0] + "\n")
    subprocess.run([sys.executable, "-m", "dvc", "plots", "show"], cwd=root, check=True, capture_output=True, env=env)
    value = check_in_browser(page, None, probe="plots")
    assert value["plots"] == n_plots and value["drawn"] < n_plots, value
