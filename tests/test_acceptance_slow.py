"""Acceptance of the default training on the built-in demonstrator (slow: ~4 min per policy on 2 cores).

Run with ``python -m pytest -q -m slow``. Each test builds the demonstrator model and trains with the default
configuration (``params.yaml`` as committed) in a temporary directory; the repository is not touched.
"""

import os

import numpy as np
import pytest

from pipeline.config import compose_config

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def default_models(tmp_path_factory):
    """The demonstrator's ASE models at 30/40/50 m/s and the identified actuators (the deployment gates'
    plant), built from scratch with the default configuration."""
    from pipeline.actuators.identify import run as identify
    from pipeline.actuators.rig import run as rig
    from pipeline.model.assemble import run as assemble
    from pipeline.model.demonstrator import build_raw_matrices

    out = tmp_path_factory.mktemp("demonstrator")
    cfg = compose_config([f"paths.demonstrator_matrices={out}/raw/matrices.mat", f"paths.models={out}/models",
                          f"paths.plots={out}/plots", f"paths.metrics={out}/metrics", f"paths.rig={out}/rig",
                          f"paths.actuators={out}/actuators"])
    build_raw_matrices(cfg)
    assemble(cfg)
    rig(cfg)
    identify(cfg)
    return cfg, out


def _train(default_models, actuator_set, tmp_path, monkeypatch):
    import torch as th

    from pipeline.control.train import load_training_models, run_stage

    th.set_num_threads(1)
    cfg, out = default_models
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path}/mlflow.db")
    cfg = compose_config([f"paths.models={out}/models", f"paths.actuators={out}/actuators",
                          f"paths.policies={tmp_path}/policies",
                          f"paths.plots={tmp_path}/plots", f"paths.metrics={tmp_path}/metrics",
                          f"train.mlflow_artifacts={tmp_path}/mlartifacts"])
    return run_stage(cfg, actuator_set, load_training_models(cfg), params_file=None)


def test_default_flap4_training_meets_the_issue_acceptance(default_models, tmp_path, monkeypatch):
    """The linear training metrics of the exported policy, and issue 13's acceptance on the train stage's own
    verification (the deployment gates on the verify stage's plant: identified actuators, sensor delay and
    1 m/s^2 noise) for the default recipe's 5 seeds: their median and the exported seed. Measured (commit
    ccbf5a6): median 83.1 % / 77.3 %, exported seed 2 with GM 8.1 dB and PM 53.7 / 47.7 / 40.8 deg at
    30 / 40 / 50 m/s, 5 of 5 seeds passing, ~160 s."""
    metrics = _train(default_models, "flap4", tmp_path, monkeypatch)
    assert metrics["wrbm_reduction_pct_8p6hz"] >= 60.0
    assert metrics["chirp_max_attenuation_db"] >= 15.0
    assert 7.0 <= metrics["chirp_max_attenuation_hz"] <= 10.5  # near the first bending mode (8.6 Hz)
    assert metrics["train_wall_s"] <= 1800.0
    assert abs(metrics["rest_flap_offset_deg"]) < 0.5  # no flap deflection without gust
    seeds = metrics["seeds"]
    assert seeds["count"] >= 5 and seeds["passing_gates"] >= 3
    median = lambda key: seeds[key]["median"]  # noqa: E731
    assert median("selected_wrbm_reduction_pct_8p6hz_1gen") >= 65.0
    assert median("selected_wrbm_reduction_pct_8p6hz_2gen") < median("selected_wrbm_reduction_pct_8p6hz_1gen")
    assert metrics["selected_passes_gates"] is True
    for u in (30, 40, 50):
        assert metrics[f"selected_gain_margin_db_{u}ms"] >= 6.0
        assert metrics[f"selected_phase_margin_deg_{u}ms"] >= 30.0
        assert metrics[f"selected_chirp_max_amplification_db_{u}ms"] <= 7.0
    assert metrics["selected_calm_air_flap_std_deg_nonlinear"] <= 0.5
    assert metrics["selected_one_minus_cos_attenuation_db_max"] <= 0.0
    assert metrics["selected_rate_limit_wrbm_increase_pct"] > 0.0
    assert metrics["selected_sequential_max_switch_overshoot_pct"] <= 10.0


@pytest.mark.parametrize("actuator_set", ["flaps34", "flaps234", "flaps1234"])
def test_multi_flap_policies_alleviate_and_rest_at_zero(default_models, actuator_set, tmp_path, monkeypatch):
    from pipeline.sim.controllers import load_controller
    from pipeline.io.ase_model import load_ase_model, model_path
    from pipeline.verification.scenarios import jacobian_steps
    from pipeline.sim.stability import closed_loop_matrix, pole_summary, policy_jacobian

    metrics = _train(default_models, actuator_set, tmp_path, monkeypatch)
    assert metrics["wrbm_reduction_pct_8p6hz"] >= 60.0
    assert abs(metrics["rest_flap_offset_deg"]) < 0.5
    cfg, out = default_models
    actor = load_controller(tmp_path / "policies" / actuator_set / "actor_numpy.npz")
    K, u0 = policy_jacobian(actor, jacobian_steps(actor, cfg.verify.stability))
    assert np.abs(u0).max() < 1e-6
    model = load_ase_model(model_path(out / "models", 30.0))
    poles = pole_summary(closed_loop_matrix(model, actor.observation_names, actor.command_names, K), model.dt)
    assert poles.spectral_radius < 1.0  # linearised closed loop stable at the training airspeed
