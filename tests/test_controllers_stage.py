"""Stage `controllers` end to end on the single-mode toy model: the table has every controller, a zero controller
reads 0 % / 0 dB everywhere, a static gain reads its exact linear values, bad controller files are named."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from omegaconf import OmegaConf

from pipeline.comparison.registry import baselines, compared_controllers
from pipeline.comparison.stage import run_stage
from pipeline.comparison.table import LINEAR_ANALYSIS_KEYS, PER_AIRSPEED_STEMS
from pipeline.baselines.evaluation import MARGIN_COLUMNS
from pipeline.config import compose_config
from pipeline.settings import ControllersConfig, PathsConfig, group
from pipeline.sim.stability import (closed_loop_gust_response, closed_loop_matrix, plant_responses,
                                                 spectral_radius)
from pipeline.sim.controllers import StaticGainController
from pipeline.sim.controller import save_controller_file
from pipeline.sim.controllers import SACNumpyActor
from pipeline.io.ase_model import save_ase_model
from pipeline.io.errors import InputError
from pipeline.model.toy import toy_ase_model

OBS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")
CMD = ("flap4_cmd",)
LIMIT = np.deg2rad(10.0)
DAMPING_GAIN = np.array([[-2e-3, -2e-3, -6e-3, -6e-3, 0.0]])   # minus acceleration feedback [rad per m/s^2]
SPEEDS = (30.0, 40.0, 50.0)


def small_config(root):
    short = {
        "seed": 0,
        "paths": {k: str(root / k) for k in ("models", "policies", "actuators", "metrics", "plots")}
        | {"raw_matrices": str(root / "none.mat")},
        "gust": {"chirp": {"f0_hz": 2.0, "f1_hz": 20.0, "sweep_s": 8.0, "duration_s": 9.0}},
        "flow": {"envelope_airspeeds_ms": list(SPEEDS)},
        "verify": {"actuator_source": "table1", "limit_cycles": {"calm_air_s": 3.0, "settle_s": 1.0}, "chirp": {"band_hz": [3.0, 18.0], "segment_s": 2.048},
                   "one_minus_cos": {"duration_s": 1.5},
                   "harmonic": {"duration_s": 6.0, "transient_s": 3.0},
                   "stability": {"calm_air_s": 2.0}},
        "baselines": {"margin_grid": {"points": 2000}},
        "windtunnel": {"truth": {"gust_field": {"run_scatter": 0.0}}},
        "controllers": {"sac_sets": ["flap4"], "data_dir": str(root / "controllers"),
                        "tunnel": {"frequencies_hz": [7.0, 8.6, 11.0], "record_s": 4.0, "transient_s": 1.5}},
    }
    return OmegaConf.merge(compose_config(), OmegaConf.create(short))


def sac_actor(gain: np.ndarray) -> SACNumpyActor:
    """A one-layer actor ``u = limit tanh(K y / limit)``: the static gain ``K`` for small observations."""
    return SACNumpyActor([(gain.T / LIMIT, np.zeros(1))], np.ones(len(OBS)), LIMIT, OBS, CMD, 1e-3)


def write_baselines(root, controllers: dict) -> None:
    entries = {}
    for name, c in controllers.items():
        c.save(root / "baselines" / f"{name}.npz")
        entries[name] = {"family": "static_gain", "actuator_set": "flap4",
                         "controller_file": f"baselines/{name}.npz", "design": {}}
    (root / "metrics" / "summaries").mkdir(parents=True, exist_ok=True)
    (root / "metrics" / "summaries" / "baselines.json").write_text(json.dumps({"controllers": entries}))


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    root = tmp_path_factory.mktemp("controllers")
    for u in SPEEDS:
        save_ase_model(toy_ase_model(airspeed=u, n_modes=1), root / "models" / f"ase_{u:g}ms.nc")
    sac_actor(0.5 * DAMPING_GAIN).save(root / "policies" / "flap4" / "actor_numpy.npz")
    (root / "metrics").mkdir()
    write_baselines(root, {"zero_flap4": StaticGainController(np.zeros((1, 5)), OBS, CMD, 1e-3, LIMIT),
                           "damping_flap4": StaticGainController(DAMPING_GAIN, OBS, CMD, 1e-3, LIMIT)})
    cfg = small_config(root)
    summary = run_stage(cfg, root, use_mlflow=False)
    return root, cfg, summary


def test_the_table_has_every_controller_in_json_and_netcdf(stage):
    root, _, summary = stage
    names = ["flap4", "zero_flap4", "damping_flap4"]
    written = json.loads((root / "metrics" / "summaries" / "controllers.json").read_text())   # the full summary
    assert written["controller_order"] == names and sorted(written["controllers"]) == sorted(names)
    with xr.open_dataset(root / "controllers" / "table.nc") as table:
        table = table.load()
    assert list(table.controller.values) == names
    assert list(table.kind.values) == ["sac", "baseline", "baseline"]
    assert list(table.case.values) == ["linear_1gen", "nonlinear_1gen", "nonlinear_2gen", "tunnel_1gen",
                                       "tunnel_2gen"]
    e = written["controllers"]["damping_flap4"]
    row = table.sel(controller="damping_flap4")
    assert float(row.wrbm_reduction_pct.sel(case="tunnel_2gen")) == pytest.approx(
        e["tunnel_wrbm_reduction_pct_8p6hz_2gen"])
    assert float(row.chirp_max_attenuation_db.sel(airspeed=40.0)) == pytest.approx(e["chirp_max_attenuation_db_40ms"])
    # the design effort is a wall time: named (timings file and key), not held, so reruns give the same bytes
    assert written["controllers"]["flap4"]["design_effort"] == "SAC training loop"
    assert written["controllers"]["flap4"]["design_source"] == "metrics/timings/train_flap4.json:train_wall_s"
    assert e["design_effort"] == "synthesis" and e["design_source"] == (
        "metrics/timings/baselines.json:controllers.damping_flap4.design_wall_time_s")
    assert not any("wall" in key for entry in written["controllers"].values() for key in entry)
    assert "design_wall_s" not in table and list(table.design_source.values)[0].startswith("metrics/timings/")
    timings = json.loads((root / "metrics" / "timings" / "controllers.json").read_text())
    assert timings["stage_wall_s"] > 0 and set(timings["parts_s"]) == {"linear_checks_s", "simulations_s",
                                                                        "tunnel_s"}
    assert sorted(summary["figures"]) == sorted(f"controllers/{f}" for f in (
        "chirp_attenuation_30ms.png", "wrbm_reduction_by_scenario.png", "one_minus_cos_wrbm.png",
        "tunnel_sweep.png", "reduction_margin_front.png"))
    for figure in summary["figures"]:
        assert (root / "plots" / figure).read_bytes().startswith(b"\x89PNG")



def test_the_metrics_file_is_the_headline_of_the_full_summary(stage):
    """Every number in metrics/summaries/controllers.json; metrics/controllers.json the same paths cut to the
    headline keys (metric_keys.HEADLINE)."""
    root, _, summary = stage
    full = json.loads((root / "metrics" / "summaries" / "controllers.json").read_text())
    metrics = json.loads((root / "metrics" / "controllers.json").read_text())
    assert full["controllers"].keys() == summary["controllers"].keys()
    assert "controllers" not in metrics            # per-controller numbers are in the summary only
    assert any(f.endswith("summaries/controllers.json") for f in full["data_files"])
    assert metrics.items() <= full.items()
    from pipeline.io.headline import headline

    assert metrics == json.loads(json.dumps(headline("controllers.json", full)))


def cell(value) -> str:
    """How the tidy CSV writes ``value`` (pipeline.io.atomic.csv_cell): empty for None, true/false, repr."""
    return "" if value is None else str(value).lower() if isinstance(value, bool) else repr(value)


def test_the_tidy_tables_hold_the_summary_numbers_per_controller_and_airspeed(stage):
    """per_airspeed.csv: one row per controller (in controller order) and airspeed, each cell the summary's number
    to the last bit; margins.csv: one row per controller, airspeed and channel, the linear analysis' margins."""
    root, _, summary = stage
    rows = list(csv.DictReader((root / "controllers" / "per_airspeed.csv").open()))
    assert [(r["controller"], float(r["airspeed_ms"])) for r in rows] == \
        [(n, u) for n in summary["controller_order"] for u in SPEEDS]
    for r in rows:
        e, u = summary["controllers"][r["controller"]], float(r["airspeed_ms"])
        assert (r["kind"], r["family"], r["actuator_set"]) == (e["kind"], e["family"], e["actuator_set"])
        assert {s: r[s] for s in PER_AIRSPEED_STEMS} == {s: cell(e[f"{s}_{u:g}ms"]) for s in PER_AIRSPEED_STEMS}
        linear = next(x for x in e["linear_analysis"] if x["airspeed_ms"] == u)
        assert {k: r[f"linear_{k}"] for k in LINEAR_ANALYSIS_KEYS} == {k: cell(linear[k]) for k in LINEAR_ANALYSIS_KEYS}
    zero = [r for r in rows if r["controller"] == "zero_flap4"]
    assert all(r["gain_margin_db"] == "" and r["closed_loop_stable"] == "true" for r in zero)   # never crosses
    assert all(float(r["linear_wrbm_reduction_pct_at_reference"]) == 0.0 for r in zero)
    damping = [float(r["linear_wrbm_reduction_pct_at_reference"]) for r in rows if r["controller"] == "damping_flap4"]
    assert min(damping) > 20.0                                   # the test gain alleviates at every airspeed

    margins = list(csv.DictReader((root / "controllers" / "margins.csv").open()))
    assert len(margins) == len(summary["controllers"]) * len(SPEEDS) * len(CMD)
    for r in margins:
        linear = next(x for x in summary["controllers"][r["controller"]]["linear_analysis"]
                      if x["airspeed_ms"] == float(r["airspeed_ms"]))
        assert r["channel"] == "flap4_cmd"
        assert {c: r[c] for c in MARGIN_COLUMNS} == {c: cell(linear["margins_at_plant_input"]["flap4_cmd"][c])
                                                     for c in MARGIN_COLUMNS}
    assert {"controllers/per_airspeed.csv", "controllers/margins.csv"} <= \
        {str(Path(f).relative_to(root)) for f in summary["data_files"]}


def test_the_data_files_name_controller_files_relative_to_the_repository(stage):
    """No absolute path in the provenance: two checkouts with the same config and seed write the same bytes."""
    root, _, _ = stage
    files = sorted((root / "controllers").glob("*.nc"))
    assert len(files) == 4
    for path in files:
        with xr.open_dataset(path) as ds:
            attrs = dict(ds.attrs)
        assert str(root) not in json.dumps(attrs, default=str), path.name
        assert json.loads(attrs["controllers"])["flap4"] == "policies/flap4/actor_numpy.npz"

def test_zero_controller_reads_zero_reduction_and_zero_db(stage):
    _, _, summary = stage
    e = summary["controllers"]["zero_flap4"]
    for key in ("wrbm_reduction_pct_8p6hz_1gen_linear_plant", "wrbm_reduction_pct_8p6hz_1gen",
                "wrbm_reduction_pct_8p6hz_2gen", "one_minus_cos_peak_wrbm_reduction_pct_min"):
        assert e[key] == pytest.approx(0.0, abs=1e-9), key
    for u in SPEEDS:
        assert e[f"chirp_max_attenuation_db_{u:g}ms"] == pytest.approx(0.0, abs=1e-9)
        assert e[f"chirp_max_amplification_db_{u:g}ms"] == pytest.approx(0.0, abs=1e-9)
        assert e[f"closed_loop_stable_{u:g}ms"]
        assert e[f"gain_margin_db_{u:g}ms"] is None      # a zero loop never crosses
    assert e["chirp_rms_flap_deg"] == 0.0 and e["calm_air_flap_offset_deg_nonlinear"] == 0.0
    assert e["calm_air_flap_std_deg_nonlinear"] == 0.0
    # the tunnel's GLA-off and GLA-on runs are different records (noise, random phase): zero within a percent
    assert abs(e["tunnel_wrbm_reduction_pct_8p6hz_1gen"]) < 1.0
    assert abs(e["tunnel_wrbm_reduction_pct_8p6hz_2gen"]) < 1.0


def test_static_gain_on_the_single_mode_reads_its_exact_linear_values(stage):
    _, _, summary = stage
    e = summary["controllers"]["damping_flap4"]
    model = toy_ase_model(airspeed=30.0, n_modes=1)
    pr = plant_responses(model, OBS, CMD, ("Mx",), np.array([8.6]))
    exact = 100 * (1 - abs(closed_loop_gust_response(pr, DAMPING_GAIN)[0, 0, 0]) / abs(pr.ew[0, 0, 0]))
    assert exact > 20                                   # the test gain does alleviate
    # simulated steady harmonic on the linear plant (8.6 Hz interpolated from 8.4/8.6/8.8) vs the exact ratio
    assert e["wrbm_reduction_pct_8p6hz_1gen_linear_plant"] == pytest.approx(exact, abs=1.0)
    ss = (np.zeros((0, 0)), np.zeros((0, 5)), np.zeros((1, 0)), DAMPING_GAIN)
    # the linear checks are of the implementation loop (Table 1's actuators here, the sensor delay)
    from pipeline.config import compose_config
    from pipeline.sim.actuators import ActuatorParams
    from pipeline.sim.implementation import ImplementationPlant

    table1 = compose_config().actuators
    plant = ImplementationPlant(actuators=ActuatorParams.from_config(table1),
                                sensor_delay_s=float(table1.sensor_delay_s))
    for u in SPEEDS:
        loop = plant.loop_model(toy_ase_model(airspeed=u, n_modes=1))
        radius = spectral_radius(closed_loop_matrix(loop, OBS, CMD, ss))
        assert e[f"spectral_radius_{u:g}ms"] == pytest.approx(radius, rel=1e-9)
    # the nonlinear plant and the tunnel keep most of it; the SAC actor (half the gain, Jacobian linearisation)
    # is stable and alleviates less than the full gain
    assert 0.5 * exact < e["wrbm_reduction_pct_8p6hz_1gen"] < exact + 2
    assert 0.5 * exact < e["tunnel_wrbm_reduction_pct_8p6hz_1gen"] < exact + 5
    sac = summary["controllers"]["flap4"]
    assert sac["linearisation"] == "Jacobian at zero observation"
    assert 0 < sac["wrbm_reduction_pct_8p6hz_1gen_linear_plant"] < e["wrbm_reduction_pct_8p6hz_1gen_linear_plant"]
    assert sac["closed_loop_stable_all_airspeeds"]


def test_a_missing_controller_file_is_named(tmp_path):
    write_baselines(tmp_path, {"ok": StaticGainController(np.zeros((1, 5)), OBS, CMD, 1e-3, LIMIT)})
    (tmp_path / "baselines" / "ok.npz").unlink()
    with pytest.raises(InputError, match=r"baselines/ok\.npz.*no such file"):
        baselines(tmp_path / "metrics" / "summaries" / "baselines.json", tmp_path)


def test_a_controller_file_of_unknown_kind_is_named(tmp_path):
    write_baselines(tmp_path, {"odd": StaticGainController(np.zeros((1, 5)), OBS, CMD, 1e-3, LIMIT)})
    save_controller_file(tmp_path / "baselines" / "odd.npz", "mystery_kind", {"observation_names": list(OBS)},
                         {"x": np.zeros(1)})
    with pytest.raises(InputError, match=r"baselines/odd\.npz.*meta\.kind.*mystery_kind"):
        baselines(tmp_path / "metrics" / "summaries" / "baselines.json", tmp_path)


def test_a_missing_policy_is_named_and_training_metrics_are_not_needed(tmp_path):
    cfg = small_config(tmp_path)
    write_baselines(tmp_path, {"ok": StaticGainController(np.zeros((1, 5)), OBS, CMD, 1e-3, LIMIT)})
    with pytest.raises(InputError, match=r"policies/flap4/actor_numpy\.npz.*no such file"):
        compared_controllers(group(cfg.controllers, ControllersConfig, "controllers"),
                             group(cfg.paths, PathsConfig, "paths"), tmp_path)
    sac_actor(DAMPING_GAIN).save(tmp_path / "policies" / "flap4" / "actor_numpy.npz")
    names = [c.name for c in compared_controllers(group(cfg.controllers, ControllersConfig, "controllers"),
                             group(cfg.paths, PathsConfig, "paths"), tmp_path)]   # no metrics/train_flap4.json: not read
    assert names == ["flap4", "ok"]
