"""DVC metrics are headline numbers: no key DVC reserves, the per-controller detail in data files."""

from __future__ import annotations

from types import SimpleNamespace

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


def test_the_default_report_table_needs_only_headline_keys():
    """Every key the report's controller table shows survives the cut of metrics/controllers.json."""
    from pipeline.comparison.stage import HEADLINE_ENTRY_KEYS

    from pipeline.io.metric_keys import KeyContext
    from pipeline.report.controller_table import table_columns

    cfg = compose_config()
    context = KeyContext(8.6, tuple(cfg.flow.airspeeds_ms), float(cfg.flow.airspeed_ms))   # the keys are templates
    shown = {k for column in table_columns(cfg.report.controller_table, context) for k in column.keys}
    entry = {k: 1.0 for k in shown} | {"chirp_max_attenuation_frequency_hz_30ms": 9.0, "verification_detail": {}}
    kept = select(entry, HEADLINE_ENTRY_KEYS)
    assert set(kept) == shown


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
    import json

    from pipeline.config import REPO_ROOT

    return json.loads((REPO_ROOT / "metrics" / name).read_text())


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
    from pipeline.control.baselines.__main__ import linear_tables
    from pipeline.control.baselines.evaluation import EVALUATION_COLUMNS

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
