"""Stages `windtunnel` and `compare` end to end on the toy model with hand-made controllers (seconds)."""

import json

import netCDF4
import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.config import compose_config
from pipeline.sim.controllers import StaticGainController
from pipeline.io.ase_model import save_ase_model
from pipeline.model.toy import toy_ase_model
from pipeline.windtunnel import compare, virtual
from pipeline.windtunnel.campaign import SIGNAL_UNITS, read_campaign

POLICY_FLAPS = {"flap4": ["flap4"], "flaps34": ["flap3", "flap4"], "flaps234": ["flap2", "flap3", "flap4"],
                "flaps1234": ["flap1", "flap2", "flap3", "flap4"]}


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A tiny project: toy model, four velocity-feedback 'policies', a short test matrix."""
    root = tmp_path_factory.mktemp("wt")
    save_ase_model(toy_ase_model(), root / "models" / "ase_30ms.nc")
    for label, flaps in POLICY_FLAPS.items():
        gain = np.full((len(flaps), 1), -0.15 / len(flaps))  # flap down when the wing moves up: damping
        StaticGainController(gain, ("qd01",), [f"{f}_cmd" for f in flaps], 1e-3, np.deg2rad(10)).save(
            root / "policies" / label / "actor_numpy.npz")
    cfg = compose_config([
        f"paths.models={root}/models", f"paths.policies={root}/policies", f"paths.campaign={root}/campaign",
        f"paths.compare={root}/compare", f"paths.metrics={root}/metrics", f"paths.plots={root}/plots",
        f"paths.raw_matrices={root}/none.mat", f"paths.actuators={root}/actuators",
        "windtunnel.sweep.frequencies_hz=[7.0,8.6,11.0]", "windtunnel.sweep.record_s=4.0",
        "windtunnel.sequential.record_s=7.5",
        "windtunnel.sequential.phases=[[0,none],[1.5,flap4],[3,flaps34],[4.5,flaps234],[6,flaps1234]]",
        "windtunnel.rate_limit.record_s=6.0", "windtunnel.rate_limit.phases=[[0,none],[1.5,flap4]]",
        "windtunnel.rate_limit.injection_s=3.5",
    ])
    params = root / "params.yaml"
    params.write_text(OmegaConf.to_yaml(cfg))
    virtual.run(params)
    return root, params, cfg


def test_campaign_has_the_paper_test_matrix_and_says_synthetic(project):
    root, _, cfg = project
    campaign = read_campaign(root / "campaign" / "campaign.nc", strict=True)
    assert campaign.attrs["source"] == "synthetic"
    stage_metrics = json.loads((root / "metrics" / "windtunnel.json").read_text())
    assert stage_metrics["runs"] == len(campaign.runs) and "stage_wall_s" not in stage_metrics
    assert json.loads((root / "metrics" / "timings" / "windtunnel.json").read_text())["stage_wall_s"] > 0
    perturbations = json.loads(campaign.attrs["perturbations"])
    assert perturbations["stiffness_scale"] == cfg.windtunnel.truth.structure.stiffness_scale
    assert 0 < perturbations["spanwise_gust_factor"] < 1
    assert all(run.meta.source == "synthetic" for run in campaign.runs)
    at_resonance = campaign.select(generators=1, controller="none", frequency_hz=8.6)
    away = campaign.select(generators=2, controller="flap4", frequency_hz=11.0)
    assert len(at_resonance) == 3 and len(away) == 2  # three repeats in the first-bending band, two elsewhere
    harmonic = campaign.select(kind="harmonic")
    assert len(harmonic) == 2 * 2 * (2 + 3 + 2)
    (sequence,) = campaign.select(kind="sequential_activation")
    assert sequence.meta.controller == "flap4>flaps34>flaps234>flaps1234" and sequence.meta.generators == 2
    (limited,) = campaign.select(kind="rate_limit")
    assert any(e.get("event") == "rate_limit" and e["rate_limit_degs"] == 400 for e in limited.meta.schedule)
    assert limited.meta.sample_rate_hz == cfg.windtunnel.daq.sample_rate_hz


def test_sequence_uses_the_flaps_of_each_phase(project):
    root, _, _ = project
    campaign = read_campaign(root / "campaign" / "campaign.nc")
    (run,) = campaign.select(kind="sequential_activation")
    t, cmd1 = run.time, run.signals["flap1_cmd"]
    assert np.all(cmd1[t < 5.9] == 0.0)  # flap 1 only in the last phase
    assert np.std(cmd1[t > 6.2]) > 0
    assert np.all(run.signals["flap4_cmd"][t < 1.4] == 0.0)  # GLA off at first


def test_compare_runs_and_writes_the_metrics(project):
    root, params, _ = project
    compare.run(params)
    metrics = json.loads((root / "metrics" / "summaries" / "compare.json").read_text())
    for key in ("exp_wrbm_reduction_pct_8p6hz_1gen", "exp_wrbm_reduction_pct_8p6hz_2gen",
                "sim_wrbm_reduction_pct_8p6hz_1gen", "sim_wrbm_reduction_pct_8p6hz_2gen"):
        assert 10 < metrics[key] < 95, key
    assert set(metrics["sim_exp_rms_error_nm"]) == {"open", "closed"}
    assert 0 < metrics["repeatability"]["max_rel_std"] < 0.2
    assert metrics["paper_published_values"]["1gen"]["reduction_pct"] == 65.0
    assert metrics["rate_limit_wrbm_p2p_nm"]["gla_off"] > metrics["rate_limit_wrbm_p2p_nm"]["gla_on"]
    # the tunnel differs from the model: stiffer and more damped, with a weaker gust field
    assert metrics["exp_wrbm_p2p_open_nm_8p6hz_1gen"] < metrics["sim_wrbm_p2p_open_nm_8p6hz_1gen"]
    for name in ("fig12_sweep_1gen.png", "fig13_sweep_2gen.png", "fig14_sequential.png", "fig15_rate_limit.png"):
        assert (root / "plots" / "compare" / name).stat().st_size > 10_000
    for name in ("sweep.nc", "runs.nc", "time_histories.nc"):
        assert (root / "compare" / name).exists()


def test_simulated_open_loop_matches_the_linear_frequency_response(project):
    """Without controller, the simulation side is the linear model: p2p = 2 |G(f)| a."""
    import xarray as xr

    root, _, cfg = project
    sweep = xr.open_dataset(root / "compare" / "sweep.nc")
    model = toy_ase_model()
    for f in (7.0, 8.6, 11.0):
        gain = abs(model.frequency_response([f], ["gust_angle"], ["Mx"])[0, 0, 0])
        expected = 2 * gain * np.deg2rad(cfg.gust.one_generator_amplitude_deg)
        simulated = float(sweep.sim_wrbm_p2p.sel(generators=1, loop="open", frequency=f))
        assert simulated == pytest.approx(expected, rel=0.01)


def test_compare_runs_on_a_hand_written_campaign_with_a_bad_run(project, tmp_path):
    """The real-data path: a campaign written with plain netCDF4 in the documented layout."""
    root, _, cfg = project
    path = tmp_path / "measured.nc"
    fs, duration = 400.0, 5.0
    t = np.arange(int(fs * duration)) / fs
    with netCDF4.Dataset(path, "w") as nc:
        nc.format_version = "1.0"
        nc.source = "measured"
        nc.campaign = "hand-written"
        k = 0
        for controller, amplitude in (("none", 80.0), ("flap4", 30.0)):
            for f in (8.6, 10.0):
                for repeat in (1, 2):
                    k += 1
                    g = nc.createGroup(f"run{k:02d}")
                    g.createDimension("time", t.size)
                    v = g.createVariable("time", "f8", ("time",))
                    v[:], v.units = t, "s"
                    for name, unit in SIGNAL_UNITS.items():
                        v = g.createVariable(name, "f4", ("time",))
                        v[:] = amplitude * np.sin(2 * np.pi * f * t) if name == "Mx" else 0.0 * t
                        v.units = unit
                    g.setncatts({"generators": 1, "frequency_hz": f, "airspeed_ms": 30.0, "controller": controller,
                                 "repeat": repeat, "sample_rate_hz": fs, "source": "measured"})
        bad = nc.createGroup("run_broken")  # no variables at all
        bad.setncatts({"generators": 1, "frequency_hz": 8.6, "airspeed_ms": 30.0, "controller": "none",
                       "repeat": 3, "sample_rate_hz": fs, "source": "measured"})
    cfg2 = OmegaConf.merge(cfg, {"compare": {"campaign": str(path)}, "paths": {"metrics": str(tmp_path / "m"),
                                 "compare": str(tmp_path / "c"), "plots": str(tmp_path / "p")}})
    params = tmp_path / "params.yaml"
    params.write_text(OmegaConf.to_yaml(cfg2))
    # a previous campaign's outputs for scheduled and two-generator runs, which this campaign does not have
    stale = [tmp_path / "c" / "time_histories.nc", tmp_path / "p" / "compare" / "fig13_sweep_2gen.png",
             tmp_path / "p" / "compare" / "fig14_sequential.png", tmp_path / "p" / "compare" / "fig15_rate_limit.png"]
    for path_ in stale:
        path_.parent.mkdir(parents=True, exist_ok=True)
        path_.write_bytes(b"previous campaign")
    compare.run(params)
    assert [p.name for p in stale if p.exists()] == []  # issue 14, finding 6: not left to pass as this campaign's
    assert (tmp_path / "p" / "compare" / "fig12_sweep_1gen.png").exists()
    metrics = json.loads((tmp_path / "m" / "summaries" / "compare.json").read_text())
    assert metrics["exp_wrbm_reduction_pct_8p6hz_1gen"] == pytest.approx(100 * (1 - 30 / 80), abs=0.5)
    assert metrics["exp_wrbm_p2p_open_nm_8p6hz_1gen"] == pytest.approx(160.0, rel=0.01)
    assert metrics["n_rejected"] == 1 and "run_broken" in metrics["rejected_runs"][0]
