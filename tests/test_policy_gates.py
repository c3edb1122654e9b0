"""Deployment gates (pipeline/control/gates.py), selection by gates, CAPS smoothness terms, flap-rate reward."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th
from omegaconf import OmegaConf

from pipeline.sim.actuators import ActuatorParams
from pipeline.config import compose_config, scenario_settings, training_settings
from pipeline.control.gates import HARMONIC_NEIGHBOURS_HZ, GateEvaluator, Gates, gate_quantities
from pipeline.control.smoothness import SmoothnessWeights, smoothness_loss
from pipeline.control.task import RewardWeights, reward
from pipeline.control.training import (GatesNotPassed, SelectionSettings, TrainingRun, gates_not_passed_message,
                                       report_gates_not_passed, select_policy,
                                       selection_settings, train_policy)
from pipeline.io import metric_keys as keys
from pipeline.io.errors import ConfigError
from pipeline.model.toy import toy_ase_model
from pipeline.verification import scenarios
from pipeline.sim.implementation import ImplementationPlant

from test_closed_loop import StaticGain
from test_compiled_loop import sac_actor
from test_train import TINY
from test_verification_stage import ACC, DAMPER, small_config

GATES = {"airspeeds_ms": [30.0, 40.0, 50.0], "gain_margin_db_min": 6.0, "phase_margin_deg_min": 45.0,
         "amplification_db_max": 7.0, "calm_air_flap_std_deg_max": 0.5, "one_minus_cos_attenuation_db_max": 0.0}


def _train_and_flow(cfg):
    """The typed ``train`` and ``flow`` groups of a composed config (the arguments of ``selection_settings``)."""
    settings = training_settings(cfg)
    return settings.train, settings.flow


def good_quantities() -> dict:
    q = {"n_commands": 1.0, "calm_air_flap_std_deg_nonlinear": 0.1, "one_minus_cos_attenuation_db_max": -1.0,
         "wrbm_reduction_pct_8p6hz_1gen": 80.0, "reference_frequency_hz": 8.6}
    for u in (30, 40, 50):
        q.update({f"gain_margin_db_{u}ms": 10.0, f"phase_margin_deg_{u}ms": 60.0,
                  f"chirp_max_amplification_db_{u}ms": 2.0, f"closed_loop_spectral_radius_{u}ms": 0.99})
    return q


# ---- the gates ------------------------------------------------------------------------------------------
def test_gates_pass_and_name_what_is_missed():
    gates = Gates.from_config(GATES)
    q = good_quantities()
    assert gates.check(q) == []
    q["phase_margin_deg_50ms"] = 30.0
    q["calm_air_flap_std_deg_nonlinear"] = 2.4
    missed = gates.check(q)
    assert len(missed) == 2
    assert missed[0].startswith("phase_margin_deg_min: phase_margin_deg_50ms = 30")
    assert missed[1].startswith("calm_air_flap_std_deg_max: calm_air_flap_std_deg_nonlinear = 2.4")
    # a missing or NaN quantity misses its gate; an infinite margin (no crossing) passes
    q = good_quantities()
    del q["gain_margin_db_40ms"]
    q["phase_margin_deg_30ms"] = np.inf
    q["one_minus_cos_attenuation_db_max"] = float("nan")
    assert [m.split(":")[0] for m in gates.check(q)] == ["gain_margin_db_min", "one_minus_cos_attenuation_db_max"]
    # a null gate is not checked
    assert Gates.from_config({**GATES, "calm_air_flap_std_deg_max": None}).check(
        {**good_quantities(), "calm_air_flap_std_deg_nonlinear": 9.0}) == []


def test_gates_for_several_flaps_require_stability_instead_of_margins():
    gates = Gates.from_config(GATES)
    q = {k: v for k, v in good_quantities().items() if not k.startswith(("gain_margin", "phase_margin"))}
    q["n_commands"] = 2.0
    assert gates.check(q) == []
    q["closed_loop_spectral_radius_40ms"] = 1.01
    assert len(gates.check(q)) == 2        # gain and phase margin gates both fall back to stability


def test_reduction_gate_reads_the_key_of_the_reference_frequency():
    gates = Gates.from_config({"airspeeds_ms": [30.0], "reduction_pct_1gen_min": 65.0})
    assert gates.check({"reference_frequency_hz": 8.6, "wrbm_reduction_pct_8p6hz_1gen": 70.0}) == []
    missed = gates.check({"reference_frequency_hz": 8.6, "wrbm_reduction_pct_8p6hz_1gen": 60.0})
    assert missed == ["reduction_pct_1gen_min: wrbm_reduction_pct_8p6hz_1gen = 60 (>= 65)"]


def test_rate_limit_gate_needs_a_rise_below_gla_off():
    gates = Gates.from_config({"airspeeds_ms": [30.0], "rate_limit_increase_pct_min": 0.0})
    q = {"rate_limit_wrbm_increase_pct": 5.0, "rate_limit_wrbm_p2p_after_nm": 30.0, "rate_limit_wrbm_p2p_open_nm": 167.0}
    assert gates.check(q) == []
    assert len(gates.check({**q, "rate_limit_wrbm_increase_pct": -36.0})) == 1
    assert len(gates.check({**q, "rate_limit_wrbm_p2p_after_nm": 170.0})) == 1
    # P3 is the nominal set's scenario: a set it does not apply to is not gated on it, a missing value is
    assert gates.check({"rate_limit_gate_applies": 0.0}) == []
    assert len(gates.check({"rate_limit_gate_applies": 1.0})) == 2


def test_attenuation_gate_reads_the_nominal_airspeeds_key():
    gates = Gates.from_config({"airspeeds_ms": [30.0, 40.0, 50.0], "attenuation_db_min": 15.0})
    q = {"nominal_airspeed_ms": 30.0, "chirp_max_attenuation_db_30ms": 15.6, "chirp_max_attenuation_db_50ms": 9.0}
    assert gates.check(q) == []                     # 50 m/s is not gated: P5 is about the nominal airspeed
    assert gates.check({**q, "chirp_max_attenuation_db_30ms": 13.8}) == [
        "attenuation_db_min: chirp_max_attenuation_db_30ms = 13.8 (>= 15)"]
    assert gates.check({**q, "nominal_airspeed_ms": 40.0}) == [
        "attenuation_db_min: chirp_max_attenuation_db_40ms = missing (>= 15)"]
    assert gates.check({"chirp_max_attenuation_db_30ms": 20.0}) == ["attenuation_db_min: nominal_airspeed_ms missing"]


@pytest.mark.parametrize("name, value", [("gain_margin_db_min", "six"), ("phase_margin_deg_min", float("inf")),
                                         ("calm_air_flap_std_deg_max", True), ("attenuation_db_min", "15 dB"), ("airspeeds_ms", []),
                                         ("airspeeds_ms", [30.0, -40.0]), ("margin_db", 6.0)])
def test_a_bad_gate_value_names_its_key(name, value):
    with pytest.raises(ConfigError, match=f"train.selection.gates.{name}"):
        Gates.from_config({**GATES, name: value})


def test_selection_config_is_validated_with_the_key_named():
    # at composition (the schema, pipeline/settings) ...
    for override, key in (("train.selection.on_no_pass=ignore", "train.selection.on_no_pass"),
                          ("train.selection.gates.gain_margin_db_min=abc", "train.selection.gates.gain_margin_db_min"),
                          ("train.policy_selection=best", "train.policy_selection"),
                          ("train.seeds.export=best", "train.seeds.export")):
        with pytest.raises(ConfigError, match=key):
            compose_config(["train.policy_selection=gates", override])
    # ... and by the library for a node built elsewhere
    cfg = compose_config(["train.policy_selection=gates"])
    cfg.train.selection.on_no_pass = "ignore"
    with pytest.raises(ConfigError, match="train.selection.on_no_pass"):
        selection_settings(*_train_and_flow(cfg))
    settings = selection_settings(*_train_and_flow(compose_config(["train=sac_paper", "train.policy_selection=gates"])))
    assert settings.gates.airspeeds_ms == (30.0, 35.0, 40.0, 45.0, 50.0)     # null: flow.envelope_airspeeds_ms
    assert settings.gates.gain_margin_db_min == 6.0 and settings.on_no_pass == "fail"
    assert settings.gates.phase_margin_deg_min == 45.0


# ---- selection on a synthetic history ---------------------------------------------------------------------
class _Actor:
    """Stands in for the SB3 actor: remembers which state was loaded."""

    def __init__(self):
        self.loaded = None

    def load_state_dict(self, state):
        self.loaded = state


def synthetic_run(missed_per_checkpoint) -> TrainingRun:
    model = type("Model", (), {})()
    model.actor = _Actor()
    checkpoints = [{"actor_state": {"id": i + 1}, "env_steps": 1000 * (i + 1), "checkpoint_spectral_radius": 0.99,
                    "gates": {"gain_margin_db_30ms": 10.0 - i}, "gates_missed": missed}
                   for i, missed in enumerate(missed_per_checkpoint)]
    return TrainingRun(model=model, task=None, checkpoints=checkpoints)


def test_selection_exports_the_latest_checkpoint_that_passes_every_gate():
    settings = SelectionSettings("gates", Gates.from_config(GATES), "fail")
    run = synthetic_run([["a"], [], [], ["b", "c"], ["d"]])
    chosen = select_policy(run, settings)
    assert chosen["selected_checkpoint"] == 3 and chosen["selected_passes_gates"] is True
    assert run.model.actor.loaded == {"id": 3}
    assert chosen["selected_gain_margin_db_30ms"] == 8.0
    assert "passing all gates" in chosen["selection_reason"]
    assert chosen["checkpoint_gates_missed"] == [1, 0, 0, 2, 1]


def test_selection_can_export_the_passing_checkpoint_with_the_largest_reduction():
    run = synthetic_run([[], [], ["a"], [], []])
    reductions = [40.0, 66.0, 80.0, 61.0, 66.0]        # checkpoint 3 reduces most but misses a gate
    for c, r in zip(run.checkpoints, reductions):
        c["gates"].update({"reference_frequency_hz": 8.6, keys.wrbm_reduction(8.6, 1): r})
    chosen = select_policy(run, SelectionSettings("gates", Gates.from_config(GATES), "fail", "best"))
    assert chosen["selected_checkpoint"] == 5 and run.model.actor.loaded == {"id": 5}   # the later of two 66 %
    assert "largest reduction" in chosen["selection_reason"] and "(66.0 %)" in chosen["selection_reason"]
    latest = select_policy(run, SelectionSettings("gates", Gates.from_config(GATES), "fail"))
    assert latest["selected_checkpoint"] == 5
    run.checkpoints[4]["gates_missed"] = ["b"]
    assert select_policy(run, SelectionSettings("gates", Gates.from_config(GATES), "fail", "best"))[
        "selected_checkpoint"] == 2


def test_selection_fails_naming_the_gates_missed_or_warns_loudly(capsys):
    run = synthetic_run([["gain_margin_db_min: gain_margin_db_50ms = 0.2 (>= 6)", "x"],
                         ["calm_air_flap_std_deg_max: calm_air_flap_std_deg_nonlinear = 2.4 (<= 0.5)"],
                         ["y", "z"]])
    with pytest.raises(GatesNotPassed, match="calm_air_flap_std_deg_max") as err:
        select_policy(run, SelectionSettings("gates", Gates.from_config(GATES), "fail"))
    assert "checkpoint 2" in str(err.value)
    assert run.model.actor.loaded is None
    import sys
    chosen = select_policy(run, SelectionSettings("gates", Gates.from_config(GATES), "warn"), stream=sys.stderr)
    assert chosen["selected_checkpoint"] == 2 and chosen["selected_passes_gates"] is False
    assert chosen["selected_gates_missed"] == run.checkpoints[1]["gates_missed"]
    assert run.model.actor.loaded == {"id": 2}
    assert "WARNING: no checkpoint of 3 passes" in capsys.readouterr().err


def test_selection_can_leave_the_report_to_the_caller(capsys):
    """With several seeds the stage reports only for the exported seed: a seed's own selection stays silent."""
    run = synthetic_run([["a"], ["b", "c"]])
    chosen = select_policy(run, SelectionSettings("gates", Gates.from_config(GATES), "fail"), report_no_pass=False)
    assert chosen["selected_checkpoint"] == 1 and chosen["selected_passes_gates"] is False
    assert capsys.readouterr().err == ""
    assert gates_not_passed_message(chosen) == ("no checkpoint of 2 passes the deployment gates "
                                                "(train.selection.gates); the closest, checkpoint 1, misses 1: a")
    with pytest.raises(GatesNotPassed, match="seed 3: no checkpoint of 2 passes"):
        report_gates_not_passed(chosen, "fail", prefix="seed 3: ")


# ---- gate quantities are the verification scenarios' numbers -------------------------------------------------
def test_gate_quantities_equal_the_verification_scenarios():
    cfg = small_config()
    models = {u: toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)}
    policy = StaticGain(np.array(DAMPER), observation_names=ACC, command_names=("flap4_cmd",))
    plant = ImplementationPlant(actuators=ActuatorParams.from_config(cfg.actuators),
                              sensor_delay_s=cfg.actuators.sensor_delay_s,
                              sensor_noise_ms2=cfg.actuators.sensor_noise_ms2, seed=3)
    q = gate_quantities(policy, models, plant, set_name="flap4", **scenario_settings(cfg))
    # the same scenarios run directly (with the plant seeded alike) give the same numbers
    f_ref = scenarios.Scenario(models=models, policies={}, plant=plant, **scenario_settings(cfg),
                               nominal_set="flap4").reference_hz
    cut = OmegaConf.merge(cfg, OmegaConf.create({"verify": {"harmonic": {"frequencies_hz": [
        f_ref - HARMONIC_NEIGHBOURS_HZ, f_ref + HARMONIC_NEIGHBOURS_HZ]}}}))
    s = scenarios.Scenario(models=models, policies={"flap4": policy}, plant=copy.deepcopy(plant),
                           **scenario_settings(cut), nominal_set="flap4")
    # in the order gate_quantities runs them, so that the noise streams match
    scenarios.chirp_time_histories(s)
    _, spectra = scenarios.airspeed_spectra(s)
    _, gusts = scenarios.one_minus_cos_gusts(s)
    _, harmonic = scenarios.harmonic_sweep(s)
    _, rate_limit = scenarios.rate_limit_injection(s)
    _, sequential = scenarios.sequential_activation(s)
    _, stability = scenarios.linearised_stability(s)
    nan = lambda v: float("nan") if v is None else v  # noqa: E731  (no margin: an unstable loop)
    for u in (30, 40, 50):
        assert q[f"gain_margin_db_{u}ms"] == pytest.approx(nan(stability[f"gain_margin_db_{u}ms"]), rel=1e-12,
                                                           nan_ok=True)
        assert q[f"phase_margin_deg_{u}ms"] == pytest.approx(nan(stability[f"phase_margin_deg_{u}ms"]),
                                                             rel=1e-12, nan_ok=True)
        assert q[f"chirp_max_amplification_db_{u}ms"] == pytest.approx(
            spectra[f"chirp_max_amplification_db_{u}ms"], rel=1e-9, nan_ok=True)
    assert q["one_minus_cos_attenuation_db_max"] == pytest.approx(
        max(gusts["one_minus_cos_attenuation_db"].values()), rel=1e-9)
    assert q["calm_air_flap_std_deg_nonlinear"] == pytest.approx(stability["calm_air_flap_std_deg_nonlinear"],
                                                                  rel=1e-9, abs=1e-12)
    for key in ("wrbm_reduction_pct_8p6hz_1gen", "wrbm_reduction_pct_8p6hz_2gen",
                "wrbm_reduction_pct_8p6hz_1gen_linear_plant"):
        assert q[key] == pytest.approx(harmonic[key], rel=1e-9)
    assert q["rate_limit_wrbm_increase_pct"] == pytest.approx(rate_limit["rate_limit_wrbm_increase_pct"], rel=1e-9)
    assert q["sequential_max_switch_overshoot_pct"] == pytest.approx(
        sequential["sequential_max_switch_overshoot_pct"], rel=1e-9, abs=1e-12)
    assert q["wrbm_reduction_pct_8p6hz_1gen"] > 10.0 and q["n_commands"] == 1.0
    assert q["nominal_airspeed_ms"] == float(cfg.flow.airspeed_ms)
    # a second evaluation sees the same noise (each checkpoint is judged on the same realisation)
    again = gate_quantities(policy, models, plant, set_name="flap4", **scenario_settings(cfg))
    assert again.keys() == q.keys()
    np.testing.assert_equal([again[k] for k in sorted(q)], [q[k] for k in sorted(q)])   # NaN (no margin) == NaN


def test_a_reused_gate_evaluator_gives_the_bits_of_a_plain_evaluation():
    """Checkpoint after checkpoint, one :class:`GateEvaluator` (the gust memo, open-loop runs taken from it, only
    the closed-loop runs stepped) gives what a fresh evaluation that reuses nothing gives, bit for bit: for a
    gain on the numpy loop and a SAC actor on the compiled one, in turn."""
    cfg = small_config()
    models = {u: toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)}
    plant = ImplementationPlant(actuators=ActuatorParams.from_config(cfg.actuators),
                                sensor_delay_s=cfg.actuators.sensor_delay_s,
                                sensor_noise_ms2=cfg.actuators.sensor_noise_ms2, seed=3)
    gain = StaticGain(np.array(DAMPER), observation_names=ACC, command_names=("flap4_cmd",))
    actor = sac_actor(ACC + ("flap4",), ("flap4_cmd",), seed=4)
    evaluator = GateEvaluator(models, plant, set_name="flap4", **scenario_settings(cfg))
    for controller in (gain, actor, gain, actor):
        plain = GateEvaluator(models, plant, set_name="flap4", **scenario_settings(cfg), reuse=False)(controller)
        reused = evaluator(controller)
        assert reused.keys() == plain.keys()
        assert [np.float64(reused[k]).tobytes() for k in plain] == [np.float64(plain[k]).tobytes() for k in plain]
    assert evaluator._gust_memo                      # the gust responses were kept


# ---- CAPS smoothness terms ------------------------------------------------------------------------------------
def test_smoothness_terms_of_a_linear_map():
    """mu(o) = o A: temporal term = mean ||(o_t - o_t+1) A||; spatial term = sigma |A| sqrt(2 / pi) for one action."""
    gen = th.Generator().manual_seed(0)
    A = th.tensor([[0.5], [-2.0], [1.0]])
    obs = th.randn(20000, 3, generator=gen)
    nxt = obs + 0.1 * th.randn(20000, 3, generator=gen)
    mu = lambda o: o @ A  # noqa: E731
    temporal = smoothness_loss(mu, obs, nxt, SmoothnessWeights(temporal=2.0))
    assert float(temporal) == pytest.approx(2.0 * float(((obs - nxt) @ A).abs().mean()), rel=1e-6)
    th.manual_seed(1)
    spatial = smoothness_loss(mu, obs, nxt, SmoothnessWeights(spatial=1.0, spatial_std=0.1))
    expected = 0.1 * float(th.linalg.vector_norm(A)) * np.sqrt(2.0 / np.pi)
    assert float(spatial) == pytest.approx(expected, rel=0.02)
    assert float(smoothness_loss(mu, obs, nxt, SmoothnessWeights())) == 0.0
    # squared: the spatial term is the command variance sigma^2 |A|^2 that the perturbation causes
    th.manual_seed(2)
    squared = smoothness_loss(mu, obs, nxt, SmoothnessWeights(spatial=1.0, spatial_std=0.1, squared=True))
    assert float(squared) == pytest.approx(0.01 * float(th.linalg.vector_norm(A)) ** 2, rel=0.03)


@pytest.mark.parametrize("key, value", [("temporal_weight", -1.0), ("spatial_weight", "x"), ("spatial_std", 0.0),
                                        ("squared", "yes")])
def test_bad_smoothness_value_names_its_key(key, value):
    node = OmegaConf.to_container(compose_config().train.sac.smoothness)
    with pytest.raises(ConfigError, match=f"train.sac.smoothness.{key}"):
        SmoothnessWeights.from_config(OmegaConf.create({**node, key: value}))


def test_smoothness_regularisation_enters_the_actor_update_and_lowers_the_gain():
    """Same seed, same replay data, 60 SB3 updates: with a large CAPS weight the actor's sensitivity to a small
    observation perturbation falls well below that of the plain update, and the loss value is recorded."""
    from stable_baselines3.common.logger import Logger

    from pipeline.control.env import GLAVecEnv, training_plant
    from pipeline.config import training_settings
    from pipeline.control.task import task_for
    from pipeline.control.training import build_agent, schedule_from_config

    def sensitivity(weight):
        cfg = compose_config(TINY + ["train.sac.learning_rate=1e-3", f"train.sac.smoothness.spatial_weight={weight}",
                                     f"train.sac.smoothness.temporal_weight={weight}"])
        model = toy_ase_model()
        task = task_for(training_settings(cfg), model.dt, "flap4")
        env = GLAVecEnv([training_plant(model, task)], task, 1)
        agent = build_agent(cfg.train, env, schedule_from_config(cfg.train), seed=0)
        agent.set_logger(Logger(folder=None, output_formats=[]))
        rng = np.random.default_rng(0)
        for _ in range(500):
            o = rng.standard_normal((1, 5)).astype(np.float32)
            agent.replay_buffer.add(o, o + 0.1 * rng.standard_normal((1, 5)).astype(np.float32),
                                    rng.uniform(-1, 1, (1, 1)).astype(np.float32), rng.uniform(0, 1, 1),
                                    np.array([False]), [{}])
        agent.train(gradient_steps=60, batch_size=32)
        obs = th.as_tensor(rng.standard_normal((500, 5)), dtype=th.float32)
        with th.no_grad():
            a = agent.actor(obs, deterministic=True)
            b = agent.actor(obs + 0.05 * th.randn_like(obs), deterministic=True)
        return float((a - b).abs().mean()), agent

    plain, agent_plain = sensitivity(0.0)
    smooth, agent_smooth = sensitivity(1000.0)
    assert smooth < 0.3 * plain
    assert getattr(agent_smooth, "smoothness_last", None) is not None
    assert not hasattr(agent_plain, "smoothness_last")


# ---- flap-rate reward -----------------------------------------------------------------------------------------
def test_flap_rate_term_of_the_reward():
    acc, integral = np.array([[1.0, 2.0]]), np.array([[0.5, 0.0]])
    flap = np.deg2rad(np.array([[2.0]]))
    rate = np.deg2rad(np.array([[300.0]]))
    w = RewardWeights(0.1, 0.1, 0.1, flap_rate=1e-5)
    expected = 1.0 / (1.0 + 0.1 * 5.0 + 0.1 * 0.25 + 0.1 * 4.0 + 1e-5 * 300.0 ** 2)
    assert reward(acc, integral, flap, w, rate)[0] == pytest.approx(expected, rel=1e-12)
    assert reward(acc, integral, flap, RewardWeights(0.1, 0.1, 0.1))[0] == pytest.approx(
        1.0 / (1.0 + 0.5 + 0.025 + 0.4), rel=1e-12)
    with pytest.raises(ValueError, match="flap rates"):
        reward(acc, integral, flap, w)


def test_simulator_penalises_the_measured_flap_rate():
    """With only the flap-rate weight on, the step reward is 1 / (1 + w (d delta / dt)^2) of the flap output."""
    from pipeline.control.env import training_plant
    from pipeline.control.simulator import BatchedGLASimulator
    from pipeline.config import training_settings
    from pipeline.control.task import task_for

    model = toy_ase_model()
    cfg = compose_config(TINY + ["train.reward.w_acceleration=0", "train.reward.w_integrated_acceleration=0",
                                 "train.reward.w_flap_total=0", "train.reward.w_flap_rate_total=1e-5"])
    task = task_for(training_settings(cfg), model.dt, "flap4")
    sim = BatchedGLASimulator([training_plant(model, task)], task, 1)
    sim.reset()
    flaps = []
    for a in (0.5, 0.5, -0.3):
        r = sim.step(np.array([[a]])).reward[0]
        flaps.append(sim.last_outputs[0, sim._i_flap[0]])
        rate = (flaps[-1] - (flaps[-2] if len(flaps) > 1 else 0.0)) / task.dt
        assert r == pytest.approx(1.0 / (1.0 + 1e-5 * np.rad2deg(rate) ** 2), rel=1e-9)


# ---- the train stage: seeds, gates, MLflow parent and child runs -----------------------------------------------
def _stage_config(tmp_path, extra):
    return compose_config(TINY + [f"paths.policies={tmp_path / 'policies'}", f"paths.metrics={tmp_path / 'metrics'}",
                                  f"paths.plots={tmp_path / 'plots'}", f"train.mlflow_artifacts={tmp_path / 'art'}",
                                  "verify.actuator_source=table1", "train.policy_selection=gates",
                                  "verify.one_minus_cos.duration_s=0.5", "verify.harmonic.duration_s=3.0",
                                  "verify.harmonic.transient_s=1.5", "verify.rate_limit.duration_s=6.0",
                                  "verify.rate_limit.controller_on_s=1.0", "verify.rate_limit.controller_off_s=5.0",
                                  "verify.rate_limit.injection_s=3.0", "verify.rate_limit.settle_s=0.7",
                                  "verify.sequential.segment_s=1.5", "verify.sequential.settle_s=0.7",
                                  "verify.stability.n_frequencies=2000", "verify.stability.calm_air_s=1.0",
                                  "verify.chirp.segment_s=0.25", "verify.chirp.band_hz=[5.0,12.0]"] + extra)


def test_stage_trains_seeds_reports_intervals_and_exports_the_stated_seed(tmp_path, monkeypatch):
    import json

    import mlflow

    from pipeline.control.train import run_stage

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    cfg = _stage_config(tmp_path, ["train.seeds.count=3", "train.selection.on_no_pass=warn"])
    models = [toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)]
    metrics = run_stage(cfg, "flap4", models[:1], params_file=None, check_models=models)

    history = json.loads((tmp_path / "policies" / "flap4" / "training_history.json").read_text())
    per_seed = [s["metrics"] for s in history["per_seed"]]
    assert [s["seed"] for s in history["per_seed"]] == [0, 1, 2]
    seeds = metrics["seeds"]
    assert seeds["count"] == 3 and seeds["export_rule"] == "median"
    stats = seeds["wrbm_reduction_pct_8p6hz"]
    values = [m["wrbm_reduction_pct_8p6hz"] for m in per_seed]
    assert stats["median"] == pytest.approx(np.median(values)) and stats["n_seeds"] == 3
    assert stats["ci_low"] <= stats["median"] <= stats["ci_high"]
    assert "selected_gain_margin_db_30ms" in seeds       # gate quantities get intervals too
    # the exported seed is the stated one: the median reduction among the seeds passing the gates (else all)
    passing = [i for i, m in enumerate(per_seed) if m["selected_passes_gates"]] or [0, 1, 2]
    ranked = sorted(passing, key=lambda i: values[i])
    assert seeds["exported_seed"] == ranked[(len(ranked) - 1) // 2] == history["exported_seed"]
    assert metrics["wrbm_reduction_pct_8p6hz"] == values[seeds["exported_seed"]]
    assert all(len(c["gates_missed"]) == c["checkpoint_gates_missed"] for c in history["checkpoints"])

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    runs = mlflow.search_runs(experiment_names=[str(cfg.mlflow.experiment)], output_format="list")
    children = sorted(r.info.run_name for r in runs if "mlflow.parentRunId" in r.data.tags)
    assert children == ["train flap4 seed0", "train flap4 seed1", "train flap4 seed2"]
    parent = next(r for r in runs if "mlflow.parentRunId" not in r.data.tags)
    assert parent.data.tags["policy_selection"] == "gates" and "selection_reason" in parent.data.tags
    assert "seeds.wrbm_reduction_pct_8p6hz.ci_high" in parent.data.metrics


def test_stage_fails_naming_the_gates_no_checkpoint_passes(tmp_path, monkeypatch):
    from pipeline.control.train import run_stage

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    cfg = _stage_config(tmp_path, ["train.selection.gates.gain_margin_db_min=1000", "train.checkpoints=1"])
    models = [toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)]
    with pytest.raises(GatesNotPassed, match="gain_margin_db_min: gain_margin_db_30ms"):
        run_stage(cfg, "flap4", models[:1], params_file=None, check_models=models)
    assert not (tmp_path / "policies" / "flap4" / "actor_numpy.npz").exists()


def test_with_several_seeds_the_stage_fails_only_when_no_seed_passes(tmp_path, monkeypatch):
    from pipeline.control.train import run_stage

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    cfg = _stage_config(tmp_path, ["train.selection.gates.gain_margin_db_min=1000", "train.checkpoints=1",
                                   "train.seeds.count=2"])
    models = [toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)]
    with pytest.raises(GatesNotPassed, match="no seed of 2 has a passing checkpoint; seed [01]: no checkpoint of 1"):
        run_stage(cfg, "flap4", models[:1], params_file=None, check_models=models)
    assert not (tmp_path / "policies" / "flap4" / "actor_numpy.npz").exists()


def test_export_rule_takes_the_median_seed_never_silently_the_best():
    from pipeline.control.seeds import SeedSettings, exported_seed, seed_statistics

    per_seed = [{"r": 90.0, "selected_passes_gates": True}, {"r": 60.0, "selected_passes_gates": True},
                {"r": 99.0, "selected_passes_gates": False}, {"r": 75.0, "selected_passes_gates": True},
                {"r": 80.0, "selected_passes_gates": True}]
    settings = SeedSettings(count=5, rank_metric="r")
    i, reason = exported_seed(per_seed, settings)
    assert i == 3 and "4 of 5 seeds passing" in reason       # passing: 60, 75, 80, 90 -> lower middle 75
    assert exported_seed([{**m, "selected_passes_gates": False} for m in per_seed], settings)[0] == 4   # all: 80
    assert exported_seed(per_seed, SeedSettings(count=5, export="first", rank_metric="r"))[0] == 0
    s = seed_statistics([90.0, 60.0, 99.0, 75.0, 80.0])
    assert s["median"] == 80.0 and s["iqm"] == pytest.approx(np.mean([75.0, 80.0, 90.0]))
    assert s["ci_low"] <= 80.0 <= s["ci_high"] and s["ci_low"] >= 60.0 and s["ci_high"] <= 99.0
    one = seed_statistics([70.0])
    assert one["ci_low"] == one["ci_high"] == 70.0 and one["n_seeds"] == 1


@pytest.mark.parametrize("key, value", [("count", 0), ("export", "best"), ("confidence", 1.5), ("resamples", 5)])
def test_bad_seed_setting_names_its_key(key, value):
    from pipeline.control.seeds import SeedSettings

    with pytest.raises(ConfigError, match=f"train.seeds.{key}"):
        SeedSettings.from_config(OmegaConf.create({key: value}))


def test_seed_count_per_actuator_set():
    """``count_by_set`` overrides ``count`` for the sets it names; an unknown set or a bad count names its key."""
    from pipeline.control.seeds import SeedSettings

    cfg = compose_config(["train=sac_paper", "train.seeds.count=3", "+train.seeds.count_by_set.flap4=5"])
    assert SeedSettings.from_config(cfg.train.seeds, "flap4").count == 5
    assert SeedSettings.from_config(cfg.train.seeds, "flaps34").count == 3
    assert SeedSettings.from_config(cfg.train.seeds).count == 3
    with pytest.raises(ConfigError, match="train.seeds.count_by_set.flap5"):
        compose_config(["+train.seeds.count_by_set.flap5=2"])
    with pytest.raises(ConfigError, match="train.seeds.count_by_set.flap4"):
        SeedSettings.from_config(OmegaConf.create({"count": 1, "count_by_set": {"flap4": 0}}), "flap4")


def test_stage_trains_seeds_as_one_fast_ensemble_with_child_runs(tmp_path, monkeypatch):
    import json

    import mlflow

    from pipeline.control.train import run_stage

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    cfg = _stage_config(tmp_path, ["train.seeds.count=3", "train.selection.on_no_pass=warn", "train.backend=fast"])
    models = [toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)]
    metrics = run_stage(cfg, "flap4", models[:1], params_file=None, check_models=models)
    history = json.loads((tmp_path / "policies" / "flap4" / "training_history.json").read_text())
    assert [s["seed"] for s in history["per_seed"]] == [0, 1, 2]
    assert metrics["seeds"]["count"] == 3 and metrics["seeds"]["wrbm_reduction_pct_8p6hz"]["n_seeds"] == 3
    assert "train_wall_s" not in history["per_seed"][0]["metrics"]          # no wall times in a cached output
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    runs = mlflow.search_runs(experiment_names=[str(cfg.mlflow.experiment)], output_format="list")
    children = {r.info.run_name: r for r in runs if "mlflow.parentRunId" in r.data.tags}
    assert sorted(children) == ["train flap4 seed0", "train flap4 seed1", "train flap4 seed2"]
    for child in children.values():     # each seed's curves and selection on its own run
        assert "episode_reward" in child.data.metrics or "checkpoint_spectral_radius" in child.data.metrics
        assert child.data.tags["policy_selection"] == "gates" and "selection_reason" in child.data.tags


def test_smoothness_terms_train_with_the_fast_backend_and_are_logged():
    """The fast learner runs the CAPS terms (its gradients are SB3's: tests/test_fast_sac.py) and logs their
    loss as SB3's ``train/smoothness_loss``."""
    cfg = compose_config(TINY + ["train.backend=fast", "train.sac.smoothness.spatial_weight=0.5",
                                 "train.sac.smoothness.squared=true"])
    from stable_baselines3.common.logger import KVWriter, Logger

    class Capture(KVWriter):
        def __init__(self):
            self.values = []

        def write(self, key_values, key_excluded, step=0):
            self.values += [v for k, v in key_values.items() if k == "train/smoothness_loss"]

    capture = Capture()
    run = train_policy(training_settings(cfg), [toy_ase_model()], "flap4",
                       sb3_logger=Logger(folder=None, output_formats=[capture]))
    assert run.model.smoothness_weights.spatial == 0.5
    assert capture.values and all(v > 0.0 for v in capture.values)


def test_the_deploy_recipe_is_the_default_and_composes_into_valid_settings():
    assert compose_config().train == compose_config(["train=sac_deploy"]).train
    cfg = compose_config(["train=sac_deploy"])
    settings = selection_settings(*_train_and_flow(cfg))
    assert settings.mode == "gates" and settings.gates.phase_margin_deg_min == 45.0
    assert settings.gates.reduction_pct_1gen_min == 50.0 and settings.gates.gain_margin_db_min == 6.0
    # the deployed loop (issue 20): no limit cycle, margins over the envelope, the delays in the training plant
    assert settings.gates.limit_cycle_flap_std_deg_max == 0.3 and settings.gates.limit_cycle_hf_flap_rms_deg_max == 0.1
    assert settings.gates.airspeeds_ms == (30.0, 35.0, 40.0, 45.0, 50.0)
    assert cfg.train.plant.actuators == "identified" and cfg.train.plant.dead_time_at_sensors
    weights = SmoothnessWeights.from_config(cfg.train.sac.smoothness)
    assert weights.squared and weights.spatial == weights.temporal == 2.0
    assert cfg.train.backend == "fast"            # the CAPS terms are in both learners
    assert cfg.train.seeds.count_by_set["flap4"] >= 5 and cfg.train.seeds.count >= 3


def test_no_passing_checkpoint_ends_the_stage_with_its_own_exit_status():
    from pipeline.control.train import EXIT_GATES_NOT_PASSED
    from pipeline.io.stage import EXIT_STATUS, error_lines, exit_status

    error = GatesNotPassed("no checkpoint of 10 passes the deployment gates: gain_margin_db_min: ...")
    assert exit_status(error) == EXIT_GATES_NOT_PASSED == 8
    assert EXIT_GATES_NOT_PASSED not in {v for k, v in EXIT_STATUS.items() if k is not GatesNotPassed}
    assert error_lines("train@flap4", error)[0].startswith("train@flap4: no checkpoint of 10 passes")
