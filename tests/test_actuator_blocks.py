"""Unit tests of the nonlinear actuator and sensor blocks, each against its defining physics."""

import math

import numpy as np
import pytest

from pipeline.sim.actuator_records import simulate_actuators
from pipeline.sim.actuators import ActuatorBank, ActuatorParams, backlash_describing_function
from pipeline.sim.sensors import SensorBank
from pipeline.sim.identified_file import read_identified_params, write_identified_params
from pipeline.config import compose_config
from pipeline.io.errors import InputError

DT = 1e-3
DEG = math.pi / 180.0


def run_bank(params, commands, n_runs=1):
    """Step a bank through commands (n_t, n_flaps), same command in every run; returns (n_t, n_runs, n_flaps)."""
    bank = ActuatorBank(params, DT, n_runs=n_runs, n_flaps=commands.shape[1])
    return np.array([bank.step(np.broadcast_to(c, (n_runs, c.size))) for c in commands])


def test_everything_off_returns_the_command():
    cmd = np.random.default_rng(1).normal(size=(50, 3))
    out = run_bank(ActuatorParams(), cmd)[:, 0]
    np.testing.assert_array_equal(out, cmd)
    zeros = ActuatorParams(time_constant_s=0.0, dead_time_s=0.0, position_limit_rad=0.0, rate_limit_rads=0.0,
                           backlash_rad=0.0)
    np.testing.assert_array_equal(run_bank(zeros, cmd)[:, 0], cmd)


def test_dead_time_delays_by_whole_samples():
    cmd = np.zeros((20, 2))
    cmd[3] = 1.0
    out = run_bank(ActuatorParams(dead_time_s=np.array([0.006, 0.002])), cmd)[:, 0]
    assert np.flatnonzero(out[:, 0]).tolist() == [9]
    assert np.flatnonzero(out[:, 1]).tolist() == [5]


def test_first_order_lag_matches_the_continuous_step_response():
    tau = 0.011
    out = run_bank(ActuatorParams(time_constant_s=tau), np.ones((40, 1)))[:, 0, 0]
    t_end_of_sample = DT * np.arange(1, 41)
    np.testing.assert_allclose(out, 1.0 - np.exp(-t_end_of_sample / tau), rtol=1e-12)


def test_slope_under_a_large_step_equals_the_rate_limit():
    rate = 700 * DEG
    params = ActuatorParams(time_constant_s=0.011, rate_limit_rads=rate)
    out = run_bank(params, np.full((120, 1), 14 * DEG))[:, 0, 0]
    slopes = np.diff(out) / DT
    assert slopes.max() == pytest.approx(rate, rel=1e-12)
    assert np.sum(np.isclose(slopes, rate)) >= 10  # a genuine ramp, not one sample
    assert out[-1] == pytest.approx(14 * DEG, rel=1e-3)  # and it still gets there


def test_position_limit_saturates_and_does_not_wind_up():
    limit = 16 * DEG
    params = ActuatorParams(rate_limit_rads=700 * DEG, position_limit_rad=limit)
    cmd = np.concatenate([np.full(100, 20 * DEG), np.full(100, 10 * DEG)])[:, None]
    out = run_bank(params, cmd)[:, 0, 0]
    assert out.max() == pytest.approx(limit)
    # coming off the stop starts at once: the first sample after the command drop already moves down
    assert out[100] == pytest.approx(limit - 700 * DEG * DT)


def test_backlash_hysteresis_loop_width_equals_b():
    b = 1.0 * DEG
    t = np.arange(4000) * DT
    cmd = 3 * DEG * np.sin(2 * np.pi * 1.0 * t)
    out = run_bank(ActuatorParams(backlash_rad=b), cmd[:, None])[:, 0, 0]
    steady = t > 1.0
    rising = steady & (np.gradient(cmd) > 0) & (np.abs(cmd) < 2 * DEG)
    falling = steady & (np.gradient(cmd) < 0) & (np.abs(cmd) < 2 * DEG)
    # on each engaged branch the flap is half the play behind the command: loop width = b
    width = np.mean(cmd[rising] - out[rising]) - np.mean(cmd[falling] - out[falling])
    assert width == pytest.approx(b, rel=1e-9)
    # and it stands still right after each reversal until the play is taken up
    assert np.ptp(out[(t >= 1.25) & (t < 1.30)]) == 0.0  # peak of the sine at 1.25 s


def test_flap_limits_lie_half_the_backlash_inside_the_servo_limit():
    params = ActuatorParams(position_limit_rad=16 * DEG, backlash_rad=1 * DEG)
    out = run_bank(params, np.array([[20 * DEG], [-20 * DEG]]))[:, 0, 0]
    np.testing.assert_allclose(out, [15.5 * DEG, -15.5 * DEG])


def test_rate_limit_of_one_flap_can_be_cut_mid_run():
    params = ActuatorParams(rate_limit_rads=700 * DEG)
    bank = ActuatorBank(params, DT, n_runs=2, n_flaps=2)
    square = np.array([10 * DEG, -10 * DEG] * 10).repeat(30)
    before = np.array([bank.step(np.full((2, 2), c)) for c in square[:300]])
    bank.set_flap_rate_limit(1, 400 * DEG)
    after = np.array([bank.step(np.full((2, 2), c)) for c in square[300:]])
    assert np.abs(np.diff(before, axis=0)).max() / DT == pytest.approx(700 * DEG)
    assert np.abs(np.diff(after[:, :, 0], axis=0)).max() / DT == pytest.approx(700 * DEG)
    assert np.abs(np.diff(after[:, :, 1], axis=0)).max() / DT == pytest.approx(400 * DEG)
    np.testing.assert_allclose(bank.rate_limit_rads, [700 * DEG, 400 * DEG])


def test_stepped_bank_equals_whole_signal_simulation():
    rng = np.random.default_rng(7)
    params = ActuatorParams(time_constant_s=np.array([0.011, 0.009, 0.0]),
                            dead_time_s=np.array([0.006, 0.003, 0.005]),
                            position_limit_rad=np.array([16, 12, 0]) * DEG,
                            rate_limit_rads=np.array([700, 500, 900]) * DEG,
                            backlash_rad=np.array([1.0, 0.0, 0.5]) * DEG,
                            scaling=np.array([1.02, 0.97, 1.0]))
    cmd = np.cumsum(rng.normal(0, 1.5 * DEG, size=(2000, 3)), axis=0)
    stepped = run_bank(params, cmd, n_runs=3)
    whole = simulate_actuators(cmd, params, DT)
    for run in range(3):
        np.testing.assert_allclose(stepped[:, run], whole, rtol=0, atol=1e-15)
    assert np.abs(whole).max() > 10 * DEG  # the limits were exercised


def test_describing_function_matches_the_simulated_fundamental():
    b, amplitude = 1.0 * DEG, 2.0 * DEG
    t = np.arange(20000) * 1e-4
    u = amplitude * np.sin(2 * np.pi * 5.0 * t)
    backlash_only = ActuatorParams(time_constant_s=None, dead_time_s=None, position_limit_rad=None,
                                   rate_limit_rads=None, backlash_rad=b, scaling=None)
    y = simulate_actuators(u[:, None], backlash_only, 1e-4)[:, 0]
    window = t >= 1.0  # whole periods after the first cycle
    phasor = lambda s: 2 * np.mean(s[window] * np.exp(-2j * np.pi * 5.0 * t[window]))
    assert phasor(y) / phasor(u) == pytest.approx(complex(backlash_describing_function(amplitude, b)), abs=1e-3)
    assert backlash_describing_function(0.4 * DEG, b) == 0


def test_sensor_bank_delay_noise_statistics_and_reproducibility():
    n_t, n_runs = 20000, 4
    sensors = SensorBank(delay_s=0.003, noise_std=[1.0, 0.5], dt=DT, n_runs=n_runs, n_sensors=2, rng=42)
    values = np.zeros((n_t, n_runs, 2))
    values[100] = 5.0
    measured = np.array([sensors.step(v) for v in values])
    noise = measured.copy()
    noise[103] -= 5.0
    spike = np.argmax(measured[:, :, 0].mean(axis=1))
    assert spike == 103  # 3 ms delay = 3 samples
    std = noise.reshape(-1, 2).std(axis=0)
    np.testing.assert_allclose(std, [1.0, 0.5], rtol=0.02)  # 80k samples: std error ~0.25 %
    assert abs(noise[:, :, 0].mean()) < 0.02
    again = SensorBank(0.003, [1.0, 0.5], DT, n_runs, 2, rng=np.random.default_rng(42))
    np.testing.assert_array_equal(np.array([again.step(v) for v in values]), measured)


def test_sensor_bank_without_delay_or_noise_is_transparent_and_quantises():
    sensors = SensorBank(None, None, DT, 1, 3, rng=0, quantisation=0.5)
    np.testing.assert_array_equal(sensors.step(np.array([[0.2, 0.3, -1.4]])), [[0.0, 0.5, -1.5]])


def test_params_from_config_convert_degrees():
    params = ActuatorParams.from_config(compose_config().actuators, flaps=["flap4"])
    assert params.flaps == ("flap4",)
    np.testing.assert_allclose(params.position_limit_rad, [math.radians(16.0)])
    np.testing.assert_allclose(params.rate_limit_rads, [math.radians(700.0)])
    np.testing.assert_allclose(params.backlash_rad, [math.radians(1.0)])
    np.testing.assert_allclose(params.time_constant_s, [0.011])


def test_identified_file_round_trip_and_errors(tmp_path):
    values = {"time_constant_s": 0.012, "dead_time_s": 0.0055, "position_limit_rad": 0.28,
              "rate_limit_rads": 12.0, "backlash_rad": 0.017, "scaling": 1.01, "frf_delay_s": 0.0056}
    path = tmp_path / "identified.json"
    write_identified_params(path, {"flap3": values, "flap4": dict(values, scaling=0.99)}, source="synthetic")
    params = read_identified_params(path, flaps=["flap4"])
    assert params.flaps == ("flap4",)
    np.testing.assert_allclose(params.scaling, [0.99])
    assert read_identified_params(path).flaps == ("flap3", "flap4")
    with pytest.raises(InputError, match="flaps.flap1"):
        read_identified_params(path, flaps=["flap1"])
    broken = path.read_text().replace('"backlash_rad": 0.017', '"backlash_rad": NaN', 1)
    (tmp_path / "broken.json").write_text(broken)
    with pytest.raises(InputError, match="backlash_rad"):
        read_identified_params(tmp_path / "broken.json")


def test_per_run_parameters_equal_separate_banks():
    """vary_runs (training's domain randomisation): each run behaves as a bank built with its own values."""
    nominal = ActuatorParams(time_constant_s=0.011, dead_time_s=0.006, position_limit_rad=16 * DEG,
                             rate_limit_rads=700 * DEG, backlash_rad=1.0 * DEG, scaling=None)
    tau = np.array([[0.008, 0.011], [0.014, 0.02]])
    rate = np.array([[300, 700], [900, 500]]) * DEG
    play = np.array([[0.5, 1.0], [1.5, 0.0]]) * DEG
    cmd = np.cumsum(np.random.default_rng(3).normal(0, 1.5 * DEG, size=(1500, 2)), axis=0)
    bank = ActuatorBank(nominal, DT, n_runs=3, n_flaps=2)
    gain = np.array([[0.5, 1.0], [2.0, 1.4]])
    bank.vary_runs(np.array([0, 2]), time_constant_s=tau, rate_limit_rads=rate, backlash_rad=play, scaling=gain)
    assert bank.varies_by_run
    varied = np.array([bank.step(np.ascontiguousarray(np.broadcast_to(c, (3, 2)))) for c in cmd])
    for run, row in ((0, 0), (2, 1)):
        own = nominal.with_values(time_constant_s=tau[row], rate_limit_rads=rate[row], backlash_rad=play[row],
                                  scaling=gain[row])
        np.testing.assert_allclose(varied[:, run], run_bank(own, cmd)[:, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(varied[:, 1], run_bank(nominal, cmd)[:, 0], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="vary_runs takes"):
        bank.vary_runs(np.array([0]), position_limit_rad=np.array([[0.1, 0.1]]))
    with pytest.raises(ValueError, match="no compiled form"):
        bank.step_parameters()


def test_per_run_dead_time_equals_separate_banks_within_the_buffers_room():
    """vary_runs(dead_time_s=...) (training's delay scatter): each run behaves as a bank built with that dead time,
    rounded to whole samples like the nominal one; the other runs and effects are untouched."""
    nominal = ActuatorParams(time_constant_s=0.011, dead_time_s=0.006, position_limit_rad=16 * DEG,
                             rate_limit_rads=700 * DEG, backlash_rad=1.0 * DEG, scaling=None)
    cmd = np.cumsum(np.random.default_rng(4).normal(0, 1.5 * DEG, size=(800, 2)), axis=0)
    bank = ActuatorBank(nominal, DT, n_runs=3, n_flaps=2, max_delay_samples=9)
    dead = np.array([[0.009, 0.009], [0.0, 0.0021]])   # 9 samples each; 0 and 2 samples
    bank.vary_runs(np.array([0, 2]), dead_time_s=dead)
    assert bank.varies_by_run
    np.testing.assert_array_equal(bank.delay_samples, [[9, 9], [6, 6], [0, 2]])
    varied = np.array([bank.step(np.ascontiguousarray(np.broadcast_to(c, (3, 2)))) for c in cmd])
    for run, row in ((0, 0), (2, 1)):
        own = run_bank(nominal.with_values(dead_time_s=np.rint(dead[row] / DT) * DT), cmd)[:, 0]
        np.testing.assert_array_equal(varied[:, run], own)
    np.testing.assert_array_equal(varied[:, 1], run_bank(nominal, cmd)[:, 0])
    assert np.abs(varied[:, 0] - varied[:, 1]).max() > 0.1 * DEG     # the delay changes the deflection
    with pytest.raises(ValueError, match="max_delay_samples"):
        bank.vary_runs(np.array([1]), dead_time_s=np.array([[0.010, 0.006]]))
    with pytest.raises(ValueError, match="no compiled form"):
        bank.step_parameters()
    # a bank without a dead time keeps none (the training config refuses such a scatter: tests/test_env.py)
    off = ActuatorBank(nominal.with_values(dead_time_s=None), DT, n_runs=1, n_flaps=2, max_delay_samples=4)
    off.vary_runs(np.array([0]), dead_time_s=np.array([[0.003, 0.003]]))
    np.testing.assert_array_equal(off.delay_samples, [0, 0])


def test_per_run_noise_scale_leaves_the_stream_and_the_other_runs():
    values = np.zeros((4000, 3, 2))
    plain = SensorBank(None, 0.5, DT, n_runs=3, n_sensors=2, rng=5)
    scaled = SensorBank(None, 0.5, DT, n_runs=3, n_sensors=2, rng=5)
    scaled.scale_noise(np.array([0, 2]), np.array([0.0, 2.0]))
    a = np.array([plain.step(v) for v in values])
    b = np.array([scaled.step(v) for v in values])
    np.testing.assert_array_equal(b[:, 0], 0.0)
    np.testing.assert_array_equal(b[:, 1], a[:, 1])
    np.testing.assert_allclose(b[:, 2], 2.0 * a[:, 2], rtol=1e-15)
    with pytest.raises(ValueError, match=">= 0"):
        scaled.scale_noise(np.array([1]), np.array([-1.0]))


def test_per_run_sensor_delay_equals_separate_banks_and_keeps_the_noise_stream():
    """vary_delay (training's sensor-delay scatter): each run measures as a bank built with its own delay, with
    the same noise; the default delay line is unchanged by the room reserved for longer delays."""
    values = np.cumsum(np.random.default_rng(6).normal(size=(300, 3, 2)), axis=0)
    def measure(bank):
        return np.array([bank.step(v) for v in values])

    plain = [measure(SensorBank(d * DT, 0.3, DT, 3, 2, rng=8)) for d in (3, 5, 0)]
    bank = SensorBank(0.003, 0.3, DT, 3, 2, rng=8, max_delay_samples=6)
    reserved_only = measure(SensorBank(0.003, 0.3, DT, 3, 2, rng=8, max_delay_samples=6))
    np.testing.assert_array_equal(reserved_only, plain[0])
    bank.vary_delay(np.array([1, 2]), np.array([5, 0]))
    assert bank.varies_by_run and list(bank.run_delay_samples) == [3, 5, 0]
    measured = measure(bank)
    for run in range(3):
        np.testing.assert_array_equal(measured[:, run], plain[run][:, run])
    with pytest.raises(ValueError, match="max_delay_samples"):
        bank.vary_delay(np.array([0]), np.array([7]))


def test_offset_adds_to_the_deflection_behind_the_backlash():
    """The zero offset o (rigging) shifts the flap's deflection: alone, out = cmd + o exactly; behind the backlash
    the loop is the same loop shifted by o; the compiled step is the NumPy step, per run too."""
    offset = np.array([0.3 * DEG, -0.2 * DEG])
    t = np.arange(4000) * DT
    cmd = np.column_stack([3 * DEG * np.sin(2 * np.pi * t), 2 * DEG * np.sin(2 * np.pi * 3 * t)])
    out = run_bank(ActuatorParams(offset_rad=offset), cmd)[:, 0]
    np.testing.assert_array_equal(out, cmd + offset)
    with_play = ActuatorParams(backlash_rad=1.0 * DEG, time_constant_s=0.011, offset_rad=offset)
    shifted = run_bank(with_play, cmd)[:, 0] - run_bank(with_play.with_values(offset_rad=None), cmd)[:, 0]
    np.testing.assert_allclose(shifted, np.broadcast_to(offset, cmd.shape), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(simulate_actuators(cmd, with_play, DT), run_bank(with_play, cmd)[:, 0])
    bank = ActuatorBank(with_play, DT, n_runs=2, n_flaps=2)
    bank.vary_runs(np.array([1]), offset_rad=np.array([[0.5 * DEG, 0.0]]))
    last = [bank.step(np.zeros((2, 2))) for _ in range(3)][-1]
    np.testing.assert_allclose(last, [offset, [0.5 * DEG, 0.0]], rtol=0, atol=1e-15)


def test_offset_is_identified_from_the_static_test_and_is_a_training_switch():
    """A rig whose true offset is spread by 0.3 deg: the static staircase's fitted zero is the identified offset,
    within identify.acceptance.offset_deg (the row's default), and the model curve carries it once;
    train.plant.offset is the switch that drops it."""
    from pipeline.actuators.identification import identify_flap
    from pipeline.actuators.identify_outputs import model_response
    from pipeline.actuators.rig import simulate_campaign
    from pipeline.control.training import CHAIN_EFFECTS

    cfg = compose_config(["rig.truth_spread.offset_deg=0.3"])
    record = simulate_campaign(cfg.actuators, cfg.rig, ["flap1"])[0]
    assert abs(record.truth["offset_rad"]) > 0.01 * DEG
    result = identify_flap(record, cfg.identify)
    identified = result.params["offset_rad"]
    assert abs(identified - record.truth["offset_rad"]) <= cfg.identify.acceptance.offset_deg * DEG
    residual = model_response(record, result, "cyclic") - record.tests["cyclic"].laser  # the offset counted once
    assert abs(float(np.mean(residual))) < 0.1 * abs(record.truth["offset_rad"])
    assert CHAIN_EFFECTS["offset"] == "offset_rad" and cfg.train.plant.offset is True
