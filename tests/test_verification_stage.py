"""The eight verification scenarios end to end on toy models with short signals, and the nonlinear blocks'
effect on the closed loop."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from omegaconf import OmegaConf

from pipeline.io.cf import DECIBEL

from pipeline.sim.actuators import ActuatorBank, ActuatorParams
from pipeline.sim.sensors import SensorBank
from pipeline.config import compose_config, scenario_settings
from pipeline.io.ase_model import ASEModel
from pipeline.model.toy import toy_ase_model
from pipeline.verification import scenarios
from pipeline.sim import stability
from pipeline.sim.engine import simulate
from pipeline.sim.response import harmonic_peak_to_peak
from pipeline.sim.implementation import ImplementationPlant
from pipeline.verification.verify import SCENARIO_FILES, provenance, run_scenarios, write_outputs

from test_closed_loop import FirstOrderBank, StaticGain, harmonic, with_flap_feedthrough

ACC = ("acc_4a", "acc_4b", "acc_5a", "acc_5b")
DAMPER = [[-2e-3, -2e-3, -6e-3, -6e-3]]  # toy: minus acceleration feedback on the outboard sensors


def set_controller(flaps):
    obs = ACC + tuple(flaps)
    gain = np.zeros((len(flaps), len(obs)))
    gain[:, :4] = DAMPER[0]
    return StaticGain(gain, observation_names=obs, command_names=tuple(f"{f}_cmd" for f in flaps))


def small_config():
    cfg = compose_config()
    short = {
        "gust": {"chirp": {"f0_hz": 2.0, "f1_hz": 20.0, "sweep_s": 8.0, "duration_s": 9.0}},
        "verify": {"chirp": {"band_hz": [3.0, 18.0], "segment_s": 2.048},
                   "one_minus_cos": {"duration_s": 1.0},
                   "harmonic": {"frequencies_hz": [8.0, 8.6, 9.2], "duration_s": 3.0, "transient_s": 1.5},
                   "sequential": {"segment_s": 1.5, "settle_s": 0.7},
                   "rate_limit": {"duration_s": 6.0, "controller_on_s": 1.0, "controller_off_s": 5.0,
                                  "injection_s": 3.0, "settle_s": 0.7},
                   "stability": {"n_frequencies": 4000},
                   "limit_cycles": {"calm_air_s": 3.0, "settle_s": 1.0, "tail_settle_s": 0.3}},
    }
    return OmegaConf.merge(cfg, OmegaConf.create(short))


@pytest.fixture(scope="module")
def stage_outputs(tmp_path_factory):
    cfg = small_config()
    models = {u: toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)}
    sets = {"flap4": ["flap4"], "flaps34": ["flap3", "flap4"], "flaps234": ["flap2", "flap3", "flap4"],
            "flaps1234": ["flap1", "flap2", "flap3", "flap4"]}
    policies = {name: set_controller(flaps) for name, flaps in sets.items()}
    plant = ImplementationPlant(actuators=ActuatorParams.from_config(cfg.actuators),
                              sensor_delay_s=cfg.actuators.sensor_delay_s,
                              sensor_noise_ms2=cfg.actuators.sensor_noise_ms2, seed=0)
    s = scenarios.Scenario(models=models, policies=policies, plant=plant, **scenario_settings(cfg),
                           nominal_set="flap4")
    datasets, metrics = run_scenarios(s)
    out = tmp_path_factory.mktemp("verify")
    attrs = provenance(cfg, plant, {k: "test" for k in sets}, ["toy"])
    write_outputs(datasets, metrics, attrs, out / "data", out / "plots", out / "metrics.json")
    return datasets, metrics, out


def test_every_scenario_file_round_trips_with_units_and_provenance(stage_outputs):
    datasets, _, out = stage_outputs
    for name, file in SCENARIO_FILES.items():
        with xr.open_dataset(out / "data" / file) as back:
            back = back.load()
        original = datasets[name]
        for var in original.data_vars:
            np.testing.assert_allclose(back[var].values, original[var].values, rtol=1e-12)
            units = original[var].attrs["units"]
            assert back[var].attrs["units"] == ("1" if units == DECIBEL else units)   # CF: dB is written "1"
        for coord in original.coords:
            assert "units" in back[coord].attrs, (name, coord)
        assert back.attrs["scenario"] == name
        assert len(back.attrs["config_hash"]) == 12
        assert json.loads(back.attrs["controllers"])["flap4"] == "test"
        assert back.attrs["data_kind"] == "simulated"


def test_figures_and_metrics_written(stage_outputs):
    _, metrics, out = stage_outputs
    pngs = sorted(p.name for p in (out / "plots").glob("*.png"))
    assert len(pngs) == 9
    written = json.loads((out / "metrics.json").read_text())
    for key in ("wrbm_reduction_pct_8p6hz_1gen", "wrbm_reduction_pct_8p6hz_2gen", "chirp_max_attenuation_db_30ms",
                "chirp_max_amplification_db_50ms", "one_minus_cos_attenuation_db", "rate_limit_wrbm_increase_pct",
                "gain_margin_db", "phase_margin_deg", "closed_loop_stable_30ms"):
        assert key in written, key
    assert set(written["one_minus_cos_attenuation_db"]) == {"H0.5m", "H1m", "H1.5m", "H2m", "H2.5m"}


def test_toy_damper_reduces_loads_in_every_scenario(stage_outputs):
    datasets, metrics, _ = stage_outputs
    assert metrics["wrbm_reduction_pct_8p6hz_1gen"] > 10
    assert metrics["chirp_max_attenuation_db_30ms"] > 1.0
    assert all(a < 0.5 for a in metrics["one_minus_cos_attenuation_db"].values())
    assert metrics["closed_loop_stable_30ms"]
    # The harmonic sweep's open loop peaks at the toy's 8.6 Hz mode.
    open_1gen = datasets["harmonic"].wrbm_p2p.sel(generators=1, loop="open")
    assert float(open_1gen.frequency[int(np.argmax(open_1gen.values))]) == pytest.approx(8.6)


def test_rate_limit_cut_shows_in_flap_rate(stage_outputs):
    datasets, metrics, _ = stage_outputs
    assert metrics["rate_limit_flap_rate_max_after_degs"] <= 400.0 * 1.01
    ds = datasets["rate_limit"]
    assert float(ds.rate_limit.sel(time=5.0, method="nearest")) == 400.0


def test_gain_margin_puts_a_pole_on_the_unit_circle():
    model = toy_ase_model()
    ctrl = set_controller(["flap4"])
    K, u0 = stability.policy_jacobian(ctrl, np.full(5, 1e-3))
    np.testing.assert_allclose(K, ctrl.K, rtol=1e-9)
    assert np.all(u0 == 0)
    freqs = np.geomspace(0.05, 500.0, 20000)
    L = stability.loop_transfer(model, K, ctrl.observation_names, "flap4_cmd", freqs)
    m = stability.stability_margins(freqs, L)
    assert np.isfinite(m.gain_margin_db)
    scaled = K * 10 ** (m.gain_margin_db / 20)
    radius = stability.pole_summary(stability.closed_loop_matrix(model, ctrl.observation_names,
                                                                 ctrl.command_names, scaled), model.dt).spectral_radius
    assert radius == pytest.approx(1.0, abs=2e-4)


def test_phase_margin_is_positive_for_a_stable_loop_with_margin():
    """``L(s) = 1 / (s (s + 1))``: gain crossing at w^2 = (sqrt 5 - 1)/2, phase margin 90 - atan(w) = 51.83 deg,
    no phase crossing (gain margin infinite). One convention everywhere: positive = margin."""
    w = np.geomspace(1e-2, 1e2, 20001)
    L = 1.0 / (1j * w * (1j * w + 1.0))
    m = stability.stability_margins(w / (2 * np.pi), L)
    w_c = np.sqrt((np.sqrt(5.0) - 1.0) / 2.0)
    assert m.phase_margin_deg == pytest.approx(90.0 - np.degrees(np.arctan(w_c)), abs=1e-3)
    assert m.phase_margin_freq_hz == pytest.approx(w_c / (2 * np.pi), rel=1e-4)
    assert m.gain_margin_db == np.inf and np.isnan(m.gain_margin_freq_hz)
    # 70 deg more lag: the crossing now lies 18.2 deg on the other side of -1. The margin is a phase *distance*
    # (stability itself is decided by the closed-loop poles, reported beside it)
    shifted = stability.stability_margins(w / (2 * np.pi), L * np.exp(-1j * np.radians(70.0)))
    assert shifted.phase_margin_deg == pytest.approx(70.0 - m.phase_margin_deg, abs=1e-3)


def test_loop_transfer_matches_frequency_response_with_feedthrough():
    model = with_flap_feedthrough(toy_ase_model())
    K = np.array(DAMPER[0] + [0.1])[None, :]
    obs = ACC + ("flap4",)
    f = np.array([3.0, 8.6, 40.0])
    L = stability.loop_transfer(model, K, obs, "flap4_cmd", f)
    G = model.frequency_response(f, ["flap4_cmd"], list(obs), discrete=True)[:, :, 0]
    D = model.D[model.output_index(list(obs)), model.input_index("flap4_cmd")]
    z = np.exp(2j * np.pi * f * model.dt)
    expected = -(G - D + D[None, :] / z[:, None]) @ K[0]  # sensors see the held (previous) command
    np.testing.assert_allclose(L, expected, rtol=1e-9)


# ---- nonlinear blocks in the loop: each changes the response in the expected direction ----------------------
def velocity_sensing_toy():
    """The toy wing whose accelerometer 5a reads the first modal velocity instead: static feedback on it is an
    ideal damper (phase-exact at every frequency), so any added delay can only reduce the alleviation."""
    model = toy_ase_model()
    C, D = model.C.copy(), model.D.copy()
    C[model.output_index("acc_5a")] = C[model.output_index("qd01")]
    D[model.output_index("acc_5a")] = D[model.output_index("qd01")]
    return ASEModel(**{**model.__dict__, "C": C, "D": D})


def _p2p_at_resonance(model, bank=None, sensors=None, n_t=5000):
    ctrl = StaticGain([[-0.2]], observation_names=("acc_5a",))
    r = simulate(model, ctrl, harmonic(n_t=n_t), outputs=("Mx",), actuators=bank, sensors=sensors)
    return float(harmonic_peak_to_peak(r.output("Mx")[0], model.dt, 8.6, transient_s=2.5))


def test_nonlinear_bank_with_everything_off_reproduces_linear_model():
    model = with_flap_feedthrough(toy_ase_model())
    params = ActuatorParams(time_constant_s=0.011)  # the model's own lag, nothing else
    ctrl = set_controller(["flap4"])
    gust = np.stack([harmonic(n_t=3000), harmonic(freq_hz=11.0, n_t=3000)])
    linear = simulate(model, ctrl, gust, outputs=("Mx", "acc_5a", "flap4"))
    nonlinear = simulate(model, set_controller(["flap4"]), gust, outputs=("Mx", "acc_5a", "flap4"),
                         actuators=ActuatorBank(params, model.dt, 2, 4),
                         sensors=SensorBank(None, None, model.dt, 2, 4))
    scale = np.abs(linear.outputs).max(axis=(0, 2), keepdims=True)
    np.testing.assert_allclose(nonlinear.outputs / scale, linear.outputs / scale, rtol=0, atol=1e-11)


def test_backlash_alone_degrades_alleviation_and_holds_flap_in_play():
    model = velocity_sensing_toy()
    ideal = _p2p_at_resonance(model, ActuatorBank(ActuatorParams(time_constant_s=0.011), model.dt, 1, 4))
    play = ActuatorParams(time_constant_s=0.011, backlash_rad=np.radians(1.0))
    with_play = _p2p_at_resonance(model, ActuatorBank(play, model.dt, 1, 4))
    # The play adds phase lag and removes gain at small amplitudes (its describing function): less damping.
    assert with_play > 1.05 * ideal
    # Commands smaller than half the play do not move the flap at all.
    bank = ActuatorBank(play, model.dt, 1, 4)
    r = simulate(model, StaticGain([[0.0, 0, 0, 0, 0]]), harmonic(n_t=200), outputs=("flap4",), actuators=bank)
    assert np.all(r.output("flap4") == 0)


def test_sensor_delay_alone_degrades_alleviation():
    model = velocity_sensing_toy()
    bank = lambda: ActuatorBank(ActuatorParams(time_constant_s=0.011), model.dt, 1, 4)  # noqa: E731
    prompt = _p2p_at_resonance(model, bank())
    late = _p2p_at_resonance(model, bank(), SensorBank(0.010, None, model.dt, 1, 1))
    assert late > prompt * 1.05


def test_actuator_dead_time_alone_degrades_alleviation():
    model = velocity_sensing_toy()
    prompt = _p2p_at_resonance(model, FirstOrderBank(0.011, model.dt, 1))
    delayed = _p2p_at_resonance(model, ActuatorBank(ActuatorParams(time_constant_s=0.011, dead_time_s=0.010),
                                                    model.dt, 1, 4))
    assert delayed > prompt * 1.05


class BiasedFlapFeedback:
    """An unstable policy: positive feedback of the measured Flap 4 deflection, a small bias, saturation."""

    observation_names = ("flap4",)
    command_names = ("flap4_cmd",)
    dt = 1e-3

    def reset(self, n_runs):
        pass

    def __call__(self, obs):
        return np.clip(2.5 * obs + np.radians(0.1), -np.radians(10.0), np.radians(10.0))


def test_calm_air_check_finds_a_flap_parked_at_saturation(stage_outputs):
    _, metrics, _ = stage_outputs
    assert abs(metrics["calm_air_flap_mean_deg_linear"]) < 1e-6       # the damper stays at rest
    assert abs(metrics["calm_air_flap_mean_deg_nonlinear"]) < 0.5     # (sensor noise only)
    cfg = small_config()
    model = toy_ase_model()
    plant = ImplementationPlant(actuators=ActuatorParams.from_config(cfg.actuators), seed=0)
    s = scenarios.Scenario(models={30.0: model}, policies={"flap4": BiasedFlapFeedback()}, plant=plant,
                           **scenario_settings(cfg), nominal_set="flap4")
    _, calm = scenarios._calm_air(s, 2.0)
    assert calm["calm_air_flap_mean_deg_linear"] == pytest.approx(10.0, abs=0.1)
    assert calm["calm_air_flap_std_deg_linear"] < 0.1
    assert calm["calm_air_wrbm_mean_nm_linear"] != pytest.approx(0.0, abs=1e-3)


def test_limit_cycle_probes_cover_the_envelope_and_every_tail(stage_outputs):
    datasets, metrics, _ = stage_outputs
    ds = datasets["limit_cycles"]
    assert list(ds.airspeed.values) == [30.0, 40.0, 50.0] and list(ds.actuator_set.values)[0] == "flap4"
    for u in ("30ms", "40ms", "50ms"):
        assert metrics[f"limit_cycle_flap_std_deg_calm_{u}"] >= metrics[f"limit_cycle_hf_flap_rms_deg_calm_{u}"] >= 0
    tails = [k for k in metrics if k.startswith("limit_cycle_flap_std_deg_tail_H")]
    assert len(tails) == 5 and "limit_cycle_flap_std_deg_chirp_tail" in metrics
    worst = max(v for k, v in metrics.items() if k.startswith("limit_cycle_flap_std_deg_")
                and not k.endswith("_max"))
    assert metrics["limit_cycle_flap_std_deg_max"] == pytest.approx(worst)
    assert "set_flaps34_limit_cycle_flap_std_deg_max" in metrics
    # the margins are the implementation loop's, the training model's beside them
    assert "training_model_gain_margin_db_30ms" in metrics and "disk_phase_margin_deg_30ms" in metrics


def test_dead_time_at_sensors_needs_the_chain_it_moves():
    from pipeline.io.errors import ConfigError

    with pytest.raises(ConfigError, match="train.plant.dead_time_at_sensors"):
        compose_config(["train.plant.actuators=linear", "train.plant.dead_time_at_sensors=true"])
    cfg = compose_config(["train=sac_deploy"])
    assert cfg.train.plant.dead_time_at_sensors and cfg.train.plant.sensor_delay
