"""Baseline controllers: each synthesis against a known answer on small plants, and controller files."""

import numpy as np
import pytest

from pipeline.config import compose_config
from pipeline.sim.stability import (closed_loop_matrix, controller_response, discrete_frequency_response,
                                                 input_loop_transfer, mode_near, plant_responses, spectral_radius,
                                                 stability_margins)
from pipeline.sim.controllers import LinearStateSpaceController, StaticGainController
from pipeline.baselines.damper import blend, damper_filter, tune_damper
from pipeline.baselines.lqg import lqg_controller, reduced_design_plant
from pipeline.baselines.objective import RewardObjective, design_plant_from_model
from pipeline.baselines.reduction import balanced_truncation
from pipeline.baselines.static_gain import discrete_gramian, h2_cost_and_gradient, optimise_static_gain
from pipeline.sim.controllers import load_controller
from pipeline.io.errors import ConfigError
from pipeline.model.toy import toy_ase_model

SENSORS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b")
OBS = SENSORS + ("flap4",)
CMD = ("flap4_cmd",)
LIMIT = np.deg2rad(10.0)


def _plant(model, objective=RewardObjective()):
    return design_plant_from_model(model, OBS, CMD, SENSORS, ("flap4",), objective)


def test_margins_of_an_analytic_loop():
    # L(s) = 2 / (s + 1)^3: phase -180 deg at w = sqrt(3) where |L| = 1/4 -> GM = 20 log10 4;
    # |L| = 1 at w = sqrt(2^(2/3) - 1) -> PM = 180 - 3 atan(w).
    f = np.geomspace(1e-3, 10, 20000)
    s = 2j * np.pi * f
    m = stability_margins(f, 2.0 / (s + 1) ** 3)
    w_c = np.sqrt(2 ** (2 / 3) - 1)
    assert m.gain_margin_db == pytest.approx(20 * np.log10(4), abs=1e-3)
    assert m.gain_margin_freq_hz == pytest.approx(np.sqrt(3) / (2 * np.pi), rel=1e-4)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * np.rad2deg(np.arctan(w_c)), abs=1e-3)


def test_gramian_h2_norm_equals_frequency_domain_integral():
    plant = _plant(toy_ase_model(n_modes=1))
    P = discrete_gramian(plant.A, plant.Bw @ plant.Bw.T)
    h2_gramian = np.trace(plant.Cz @ P @ plant.Cz.T)
    # (1/2pi) integral over theta of |T|^2, on a grid fine enough for the 0.05 Hz integrator leak
    f = np.linspace(-500, 500, 400001)[:-1]
    T = discrete_frequency_response(plant.A, plant.Bw, plant.Cz, np.zeros((plant.Cz.shape[0], 1)), f, plant.dt)
    h2_freq = np.mean(np.sum(np.abs(T) ** 2, axis=(1, 2)))
    assert h2_gramian == pytest.approx(h2_freq, rel=2e-3)


def test_h2_gradient_matches_finite_differences():
    plant = _plant(toy_ase_model(airspeed=50.0))
    K = np.array([[-2e-3, -1e-3, 1e-3, -2e-3, 0.3]])
    _, grad = h2_cost_and_gradient(plant, K)
    eps = 1e-7
    fd = [(h2_cost_and_gradient(plant, K + eps * e)[0] - h2_cost_and_gradient(plant, K - eps * e)[0]) / (2 * eps)
          for e in np.eye(5)[:, None, :]]
    np.testing.assert_allclose(grad.ravel(), fd, rtol=1e-4, atol=1e-6 * np.abs(grad).max())


def test_static_gain_on_a_single_mode_adds_damping_and_alleviates_at_all_speeds():
    models = {v: toy_ase_model(airspeed=v, n_modes=1) for v in (30.0, 40.0, 50.0)}
    design = optimise_static_gain([_plant(m) for m in models.values()], LIMIT)
    assert design.cost < 0.5 * design.open_loop_cost
    f = np.array([8.6])
    for m in models.values():
        Acl = closed_loop_matrix(m, OBS, CMD, design.gain)
        assert spectral_radius(Acl) < 1.0
        assert mode_near(Acl, m.dt, 8.6)[1] > 1.5 * 0.04  # bending damping raised by half at least
        pr = plant_responses(m, OBS, CMD, ("Mx",), f)
        from pipeline.sim.stability import closed_loop_gust_response
        ratio = abs(closed_loop_gust_response(pr, design.gain)[0, 0, 0]) / abs(pr.ew[0, 0, 0])
        assert ratio < 0.5


def test_damper_small_gain_adds_the_damping_of_first_order_perturbation_theory():
    # Single mode q'' + 2 zeta w q' + w^2 q = c delta with a fast actuator; acc = phi q''. With
    # delta = k H(s) acc, H = BP(s) / (s + w_l), the pole s0 moves by c k phi s0^2 H(s0) / (2 s0 + 2 zeta w).
    model = toy_ase_model(n_modes=1, tau_act=2e-4)
    w, zeta, c = 2 * np.pi * 8.6, 0.04, 50.0
    weights = np.array([0, 0, 0.5, 0.5, 0])
    phi = float(weights[:4] @ (np.array([1.2, 1.2, 1.5, 1.5]) / 1.5) ** 2)  # toy mode shape: (span / tip)^2
    k, leak_hz, bp_zeta = -4e-2, 0.5, 0.7
    s0 = -zeta * w + 1j * w * np.sqrt(1 - zeta**2)
    wb, wl = w, 2 * np.pi * leak_hz
    H = 2 * bp_zeta * wb * s0 / (s0**2 + 2 * bp_zeta * wb * s0 + wb**2) / (s0 + wl)
    s1 = s0 + c * k * phi * s0**2 * H / (2 * s0 + 2 * zeta * w)
    expected_zeta = -s1.real / abs(s1)
    ss = blend(damper_filter(k, 8.6, bp_zeta, leak_hz, model.dt), weights)
    _, zeta_cl = mode_near(closed_loop_matrix(model, OBS, CMD, ss), model.dt, 8.6)
    assert expected_zeta - zeta > 0.01  # the test case adds noticeable damping
    assert zeta_cl - zeta == pytest.approx(expected_zeta - zeta, rel=0.05)


def test_tuned_damper_meets_its_margins():
    model = toy_ase_model(n_modes=1)
    f = np.geomspace(0.01, 499, 3000)
    d = tune_damper(model, OBS, CMD[0], np.array([0, 0, 0.5, 0.5, 0]), 8.6, 8.6, 0.7, 0.5, 6.0, 45.0,
                    np.geomspace(1e-4, 1.0, 31), np.array([0.9, 1.0, 1.1]), f)
    pr = plant_responses(model, OBS, CMD, ("Mx",), f)
    m = stability_margins(f, input_loop_transfer(pr.yu, controller_response(d.controller_ss, f, model.dt), 0))
    assert m.gain_margin_db >= 6.0 and m.phase_margin_deg >= 45.0
    assert d.wrbm_reduction > 0.3
    _, zeta_cl = mode_near(closed_loop_matrix(model, OBS, CMD, d.controller_ss), model.dt, 8.6)
    assert zeta_cl > 0.04


def _response(A, B, C, D, w):
    """Exact continuous frequency response C (jw - A)^-1 B + D at the circular frequencies ``w``."""
    return np.array([C @ np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, B) + D for wk in w])


def test_balanced_truncation_respects_its_error_bound_and_is_exact_at_full_order():
    m = toy_ase_model()
    iu, iy = m.input_index(["gust_angle", "flap4_cmd"]), m.output_index(["acc_5a", "flap4", "Mx"])
    B, C, D = m.B[:, iu], m.C[iy], m.D[np.ix_(iy, iu)]
    w = 2 * np.pi * np.geomspace(0.01, 500, 3000)

    full = _response(m.A, B, C, D, w)
    for order in (2, 4):
        red = balanced_truncation(m.A, B, C, D, order)
        error = np.max(np.linalg.norm(full - _response(red.A, red.B, red.C, red.D, w), ord=2, axis=(1, 2)))
        assert error <= red.error_bound * (1 + 1e-6)
    red = balanced_truncation(m.A, B, C, D, m.A.shape[0])
    np.testing.assert_allclose(_response(red.A, red.B, red.C, red.D, w), full, rtol=1e-6,
                               atol=1e-6 * np.abs(full).max())


def test_lqg_closed_loop_poles_are_regulator_and_estimator_poles():
    model = toy_ase_model(n_modes=1)
    noise = np.array([1.0] * 4 + [np.deg2rad(0.05)])
    plant, _ = reduced_design_plant(model, OBS, CMD, SENSORS, ("flap4",), RewardObjective(), 8, noise, LIMIT)
    ss, E, K, M = lqg_controller(plant, np.eye(1) * 3.0, np.array([1e-4]), noise**2)
    Ac, Bc, Cc, Dc = ss
    n = plant.A.shape[0]
    Acl = np.block([[plant.A + plant.Bu @ Dc @ plant.Cy, plant.Bu @ Cc], [Bc @ plant.Cy, Ac]])
    expected = np.r_[np.linalg.eigvals(plant.A - plant.Bu @ K), np.linalg.eigvals(plant.A @ (np.eye(n) - M @ plant.Cy))]
    got = np.linalg.eigvals(Acl)
    assert max(np.min(np.abs(got - e)) for e in expected) < 1e-6
    # and on the full toy plant it damps the bending mode at every airspeed
    for v in (30.0, 40.0, 50.0):
        full = toy_ase_model(airspeed=v, n_modes=1)
        Acl_full = closed_loop_matrix(full, OBS, CMD, ss)
        assert spectral_radius(Acl_full) < 1.0
        assert mode_near(Acl_full, full.dt, 8.6)[1] > 0.04


def test_saved_and_reloaded_baselines_give_the_same_commands(tmp_path):
    rng = np.random.default_rng(3)
    obs = rng.normal(size=(200, 3, 5)) * np.array([5, 5, 8, 8, 0.05])
    static = StaticGainController(rng.normal(size=(1, 5)) * 0.02, OBS, CMD, 1e-3, LIMIT, info={"a": 1})
    A = np.diag([0.9, 0.5, -0.2])
    dynamic = LinearStateSpaceController(A, rng.normal(size=(3, 5)), rng.normal(size=(1, 3)),
                                         rng.normal(size=(1, 5)) * 0.05, OBS, CMD, 1e-3, LIMIT,
                                         E=rng.normal(size=(3, 1)))
    for original in (static, dynamic):
        path = tmp_path / f"{original.kind}.npz"
        original.save(path)
        loaded = load_controller(path)
        assert type(loaded) is type(original) and loaded.observation_names == OBS and loaded.command_names == CMD
        original.reset(3), loaded.reset(3)
        u_a = np.array([original(o) for o in obs])
        u_b = np.array([loaded(o) for o in obs])
        np.testing.assert_array_equal(u_a, u_b)
        assert np.abs(u_a).max() == pytest.approx(LIMIT)  # the clip was active in this sequence


def test_settings_reject_unknown_sensor():
    from omegaconf import OmegaConf

    from pipeline import settings

    cfg = OmegaConf.to_container(compose_config())
    cfg["baselines"]["sensors"] = ["acc_9z"]
    with pytest.raises(ConfigError, match="baselines.sensors"):
        settings.validate(cfg)
    cfg["baselines"]["sensors"] = ["acc_5a"]        # the damper's tip blend needs acc_5b too
    with pytest.raises(ConfigError, match="baselines.damper.sensor_weights"):
        settings.validate(cfg)


def test_balanced_residualisation_is_exact_at_dc_and_respects_the_error_bound():
    m = toy_ase_model()
    iu, iy = m.input_index(["gust_angle", "flap4_cmd"]), m.output_index(["acc_5a", "flap4", "Mx"])
    B, C, D = m.B[:, iu], m.C[iy], m.D[np.ix_(iy, iu)]
    w = 2 * np.pi * np.geomspace(0.01, 500, 2000)

    full = _response(m.A, B, C, D, w)
    dc = D - C @ np.linalg.solve(m.A, B)
    for order in (2, 4):
        red = balanced_truncation(m.A, B, C, D, order, method="residualise")
        assert red.A.shape == (order, order)
        np.testing.assert_allclose(red.D - red.C @ np.linalg.solve(red.A, red.B), dc, rtol=1e-8,
                                   atol=1e-10 * np.abs(dc).max())
        error = np.max(np.linalg.norm(full - _response(red.A, red.B, red.C, red.D, w), ord=2, axis=(1, 2)))
        assert error <= red.error_bound * (1 + 1e-6)
        # truncation of the same order misses the steady state (acc_5a must stay 0 at DC for a clamped wing)
        trunc = balanced_truncation(m.A, B, C, D, order)
        assert not np.allclose(trunc.D - trunc.C @ np.linalg.solve(trunc.A, trunc.B), dc, rtol=1e-3)


def test_static_gain_acceptance_check_backs_off_to_a_passing_iterate():
    plants = [_plant(toy_ase_model(n_modes=1))]
    free = optimise_static_gain(plants, LIMIT)
    bound = 0.5 * np.abs(free.gain).max()

    def accept(K):  # stands in for "stable on the full model": only gains below half the optimum pass
        return bool(np.abs(K).max() <= bound)

    limited = optimise_static_gain(plants, LIMIT, accept=accept)
    assert free.iterations_backtracked == 0
    assert limited.iterations_backtracked > 0 and accept(limited.gain)
    assert free.cost < limited.cost < free.open_loop_cost  # an earlier iterate: better than open loop, not optimal


def test_baselines_run_through_the_verification_scenarios():
    from omegaconf import OmegaConf

    from pipeline.baselines.comparison import comparison_verify_settings, run_verification_scenarios
    from pipeline.settings import ActuatorsConfig, FlowConfig, GustConfig, VerifyConfig, group
    from pipeline.sim.implementation import build_verification_plant

    short = {"gust": {"chirp": {"f0_hz": 2.0, "f1_hz": 20.0, "sweep_s": 8.0, "duration_s": 9.0}},
             "verify": {"actuator_source": "table1", "chirp": {"band_hz": [3.0, 18.0], "segment_s": 2.048},
                        "harmonic": {"duration_s": 3.0, "transient_s": 1.5},
                        "rate_limit": {"duration_s": 6.0, "controller_on_s": 1.0, "controller_off_s": 5.0,
                                       "injection_s": 3.0, "settle_s": 0.5}}}
    cfg = OmegaConf.merge(compose_config(), short)
    verify = comparison_verify_settings(group(cfg.verify, VerifyConfig, "verify"), [8.4, 8.6, 8.8])
    plant = build_verification_plant(verify, group(cfg.actuators, ActuatorsConfig, "actuators"), int(cfg.seed), None)
    models = {v: toy_ase_model(airspeed=v, n_modes=1) for v in (30.0, 40.0, 50.0)}
    design = optimise_static_gain([_plant(m) for m in models.values()], LIMIT)
    controller = StaticGainController(design.gain, OBS, CMD, 1e-3, LIMIT)
    metrics, datasets = run_verification_scenarios("static", controller, models, plant,
                                                   group(cfg.flow, FlowConfig, "flow"),
                                                   group(cfg.gust, GustConfig, "gust"), verify)
    # the linear-model design damps the mode: the nonlinear plant keeps most of the reduction at 8.6 Hz
    assert metrics["wrbm_reduction_pct_8p6hz_1gen_linear_plant"] > 50
    assert metrics["wrbm_reduction_pct_8p6hz_1gen"] > 30
    assert metrics["chirp_max_attenuation_db_30ms"] > 3
    assert set(datasets["airspeeds"].airspeed.values) == {30.0, 40.0, 50.0}
    assert metrics["rate_limit_flap_rate_max_after_degs"] <= float(cfg.verify.rate_limit.rate_limit_degs) + 1e-6


def test_the_stage_writes_its_linear_checks_as_tidy_tables(tmp_path, monkeypatch):
    """The baselines stage on the single-mode toy models (linear checks only): linear_checks.csv and margins.csv
    beside the summary (metrics/summaries/baselines.json), one row per baseline and airspeed (and channel), every
    cell the summary's number."""
    import csv
    import json

    from omegaconf import OmegaConf

    import pipeline.baselines.__main__ as stage
    from pipeline.baselines.evaluation import EVALUATION_COLUMNS, MARGIN_COLUMNS
    from pipeline.io.ase_model import save_ase_model

    # the linear checks are of the implementation loop: Table 1's actuators here (no identify stage)
    cfg = OmegaConf.merge(compose_config(), OmegaConf.create(
        {"paths": {k: str(tmp_path / k) for k in ("models", "metrics", "plots")},
         "verify": {"actuator_source": "table1"}}))
    speeds = [float(u) for u in cfg.flow.airspeeds_ms]
    for u in speeds:
        save_ase_model(toy_ase_model(airspeed=u, n_modes=1), tmp_path / "models" / f"ase_{u:g}ms.nc")
    monkeypatch.setattr(stage, "REPO_ROOT", tmp_path)
    stage.run(cfg, use_mlflow=False, verification=False)
    out = tmp_path / "data" / "baselines"
    entries = json.loads((tmp_path / "metrics" / "summaries" / "baselines.json").read_text())["controllers"]
    rows = list(csv.DictReader((out / "linear_checks.csv").open()))
    assert sorted((r["controller"], float(r["airspeed_ms"])) for r in rows) == [(n, u) for n in sorted(entries)
                                                                               for u in speeds]

    def cell(v):
        return "" if v is None else str(v).lower() if isinstance(v, bool) else repr(v)

    for r in rows:
        e = next(x for x in entries[r["controller"]]["linear"] if x["airspeed_ms"] == float(r["airspeed_ms"]))
        assert r["wrbm_reduction_pct_at_reference"] == cell(e["wrbm_reduction_pct_at_reference"])
        assert r["stable"] == cell(e["stable"]) and r["spectral_radius"] == cell(e["spectral_radius"])
        assert r["first_mode_closed_loop_damping_ratio"] == cell(e["first_mode_closed_loop"]["damping_ratio"])
        assert set(r) == {"controller", "family", "actuator_set", *EVALUATION_COLUMNS}
    margins = list(csv.DictReader((out / "margins.csv").open()))
    n_channels = {n: len(e["linear"][0]["margins_at_plant_input"]) for n, e in entries.items()}
    assert len(margins) == sum(n_channels.values()) * len(speeds) and max(n_channels.values()) == 2
    for r in margins:
        e = next(x for x in entries[r["controller"]]["linear"] if x["airspeed_ms"] == float(r["airspeed_ms"]))
        assert {c: r[c] for c in MARGIN_COLUMNS} == {c: cell(e["margins_at_plant_input"][r["channel"]][c])
                                                     for c in MARGIN_COLUMNS}
