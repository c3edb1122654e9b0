"""The batched closed-loop simulator against a plain dense simulation of the same linear model."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.io.ase_model import ASEModel, discretise_zoh
from pipeline.model.toy import toy_ase_model
from pipeline.sim.engine import (FLAP_COMMAND_INPUTS, OFF, actuator_lag_coefficients, measured_accelerometers, rate_limit_event, simulate)
from pipeline.sim.realisation import DenseRealisation, ModalRealisation, modal_realisation

OBS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")


class StaticGain:
    """Static output feedback ``cmd = K obs`` (a hand-made controller for tests)."""

    def __init__(self, gain, observation_names=OBS, command_names=("flap4_cmd",), dt=1e-3):
        self.K = np.atleast_2d(np.asarray(gain, dtype=float))
        self.observation_names = tuple(observation_names)
        self.command_names = tuple(command_names)
        self.dt = dt
        self.calls = 0

    def reset(self, n_runs):
        self.calls = 0

    def __call__(self, obs):
        self.calls += 1
        return obs @ self.K.T


class FirstOrderBank:
    """A linear ZOH first-order actuator bank with the ActuatorBank interface (nonlinearities all off)."""

    def __init__(self, tau, dt, n_runs, n_flaps=4):
        self.a = np.exp(-dt / tau)
        self.n_runs, self.n_flaps = n_runs, n_flaps
        self.rate_limit_rads = np.full(n_flaps, np.inf)
        self.reset()

    def reset(self):
        self.delta = np.zeros((self.n_runs, self.n_flaps))

    def step(self, cmd):
        self.delta = self.a * self.delta + (1 - self.a) * cmd
        return self.delta.copy()


def dense_reference(model: ASEModel, gain, gust, outputs, obs_names=OBS, cmd_name="flap4_cmd", delay=0):
    """Straightforward x[k+1] = Ad x + Bd u loop with the simulator's sampling convention; the controller's
    command reaches the plant ``delay`` samples late (a transport delay)."""
    iu_g = model.input_index("gust_angle")
    iu_f = model.input_index(list(FLAP_COMMAND_INPUTS))
    io = model.output_index(list(obs_names))
    ir = model.output_index(list(outputs))
    jc = FLAP_COMMAND_INPUTS.index(cmd_name)
    K = np.atleast_2d(gain)
    x = np.zeros(model.n_states)
    u_prev = np.zeros(4)
    y = np.zeros((len(outputs), gust.size))
    pending = [0.0] * delay
    for k, w in enumerate(gust):
        obs = model.C[io] @ x + model.D[io, iu_g] * w + model.D[np.ix_(io, iu_f)] @ u_prev
        pending.append((K @ obs)[0])
        u = np.zeros(4)
        u[jc] = pending.pop(0)
        y[:, k] = model.C[ir] @ x + model.D[ir, iu_g] * w + model.D[np.ix_(ir, iu_f)] @ u
        x = model.Ad @ x + model.Bd[:, iu_g] * w + model.Bd[:, iu_f] @ u
        u_prev = u
    return y


def harmonic(freq_hz=8.6, amplitude=np.deg2rad(1.0), n_t=3000, dt=1e-3):
    return amplitude * np.sin(2 * np.pi * freq_hz * np.arange(n_t) * dt)


def with_flap_feedthrough(model: ASEModel) -> ASEModel:
    """The toy model with an extra flap-command feed-through to the accelerometers (as real models have)."""
    D = model.D.copy()
    for name in ("acc_4a", "acc_5a"):
        D[model.output_index(name), model.input_index("flap4_cmd")] = 3.0
    return ASEModel(**{**model.__dict__, "D": D})


GAIN = [[-2e-3, -1e-3, -4e-3, -2e-3, 0.1]]


def test_modal_realisation_open_loop_matches_dense():
    model = toy_ase_model()
    gust = harmonic()
    real = modal_realisation(model, ("gust_angle",), ("Mx", "acc_5a"))
    assert isinstance(real, ModalRealisation)
    y = real.response(gust[None, None, :])[0]
    dense = DenseRealisation(A=model.Ad, B=model.Bd[:, [0]], C=model.C[model.output_index(["Mx", "acc_5a"])],
                             D=model.D[np.ix_(model.output_index(["Mx", "acc_5a"]), [0])],
                             inputs=("gust_angle",), outputs=("Mx", "acc_5a"))
    y_ref = dense.response(gust[None, None, :])[0]
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-10 * np.abs(y_ref).max())


def test_modes_not_excited_by_the_input_are_dropped():
    model = toy_ase_model()
    # The flap commands drive actuators and structure; the gust does not drive the actuator states.
    gust_path = modal_realisation(model, ("gust_angle",), ("Mx", "acc_5a"))
    flap_path = modal_realisation(model, FLAP_COMMAND_INPUTS, ("Mx", "acc_5a"))
    actuator_pole = np.exp(-model.dt / 0.011)
    assert gust_path.n_modes == 2  # one per conjugate pair of the two structural modes
    assert not np.any(np.isclose(gust_path.poles, actuator_pole))
    assert 3 <= flap_path.n_modes <= 6  # two structural pairs + the (four-fold) actuator pole
    assert np.any(np.isclose(flap_path.poles, actuator_pole))
    only_mx = modal_realisation(model, ("gust_angle",), ("Mx",))
    assert only_mx.n_modes == 1  # the toy's WRBM reads the first mode only


@pytest.mark.parametrize("feedthrough", [False, True])
def test_closed_loop_matches_dense_reference(feedthrough):
    model = toy_ase_model()
    if feedthrough:
        model = with_flap_feedthrough(model)
    gust = harmonic()
    result = simulate(model, StaticGain(GAIN), gust, outputs=("Mx", "acc_5a", "flap4"))
    ref = dense_reference(model, GAIN, gust, ("Mx", "acc_5a", "flap4"))
    for i in range(3):
        np.testing.assert_allclose(result.outputs[0, i], ref[i], rtol=0, atol=1e-9 * np.abs(ref[i]).max())


def test_open_loop_has_no_flap_motion_and_matches_gust_response():
    model = toy_ase_model()
    gust = np.stack([harmonic(), 2 * harmonic()])
    result = simulate(model, None, gust, outputs=("Mx", "flap4"))
    assert result.outputs.shape == (2, 2, gust.shape[1])
    np.testing.assert_allclose(result.output("Mx")[1], 2 * result.output("Mx")[0], rtol=1e-12, atol=1e-9)
    assert np.all(result.output("flap4") == 0)


def test_feedback_reduces_wrbm_at_resonance():
    model = toy_ase_model()
    gust = harmonic(n_t=4000)
    open_loop = simulate(model, None, gust).output("Mx")[0, 2000:]
    # Positive flap deflection pushes the toy's first mode up, so feeding back -q_dot adds damping.
    damper = StaticGain([[-0.2]], observation_names=("qd01",))
    closed = simulate(model, damper, gust).output("Mx")[0, 2000:]
    assert np.ptp(closed) < 0.7 * np.ptp(open_loop)


def test_linear_bank_reproduces_linear_actuator_to_round_off():
    model = with_flap_feedthrough(toy_ase_model())
    gust = np.stack([harmonic(), harmonic(freq_hz=12.0)])
    tau = 0.011
    linear = simulate(model, StaticGain(GAIN), gust, outputs=("Mx", "acc_5a", "flap4"))
    bank = FirstOrderBank(tau, model.dt, n_runs=2)
    nonlinear = simulate(model, StaticGain(GAIN), gust, outputs=("Mx", "acc_5a", "flap4"), actuators=bank)
    scale = np.abs(linear.outputs).max(axis=(0, 2), keepdims=True)
    np.testing.assert_allclose(nonlinear.outputs / scale, linear.outputs / scale, rtol=0, atol=1e-11)


def test_actuator_dead_time_is_a_pure_command_delay():
    from pipeline.sim.actuators import ActuatorBank, ActuatorParams

    model = with_flap_feedthrough(toy_ase_model())
    gust = harmonic(n_t=2000)
    bank = ActuatorBank(ActuatorParams(time_constant_s=0.011, dead_time_s=0.005), model.dt, 1, 4)
    result = simulate(model, StaticGain(GAIN), gust, outputs=("Mx", "acc_5a", "flap4"), actuators=bank)
    ref = dense_reference(model, GAIN, gust, ("Mx", "acc_5a", "flap4"), delay=5)
    undelayed = dense_reference(model, GAIN, gust, ("Mx", "acc_5a", "flap4"))
    for i in range(3):
        np.testing.assert_allclose(result.outputs[0, i], ref[i], rtol=0, atol=1e-9 * np.abs(ref[i]).max())
    assert np.abs(ref[2] - undelayed[2]).max() > 0.05 * np.abs(undelayed[2]).max()  # the delay matters here


def test_actuator_lag_coefficients_of_toy():
    model = toy_ase_model(tau_act=0.011)
    index, a, b = actuator_lag_coefficients(model)
    assert [model.states[i] for i in index] == ["act1", "act2", "act3", "act4"]
    np.testing.assert_allclose(a, np.exp(-1e-3 / 0.011))
    np.testing.assert_allclose(b, 1 - np.exp(-1e-3 / 0.011))


def test_boolean_schedule_switches_controller_off():
    model = toy_ase_model()
    gust = harmonic(n_t=2000)
    on = np.arange(2000) >= 1000
    ctrl = StaticGain(GAIN)
    result = simulate(model, ctrl, gust, outputs=("flap4",), schedule=on)
    assert np.all(result.flap_commands[0, 3, :1000] == 0)
    assert np.any(result.flap_commands[0, 3, 1000:] != 0)
    assert ctrl.calls == 1000  # inactive controllers are not evaluated


def test_sequential_controllers_command_their_own_flaps():
    model = toy_ase_model()
    gust = harmonic(n_t=3000)
    c4 = StaticGain(GAIN)
    c34 = StaticGain([GAIN[0][:4] + [0.1, 0.0], GAIN[0][:4] + [0.0, 0.1]], observation_names=OBS[:4] + ("flap3", "flap4"),
                     command_names=("flap3_cmd", "flap4_cmd"))
    sched = np.repeat([OFF, 0, 1], 1000)
    result = simulate(model, [c4, c34], gust, outputs=("Mx",), schedule=sched)
    cmd = result.flap_commands[0]
    assert np.all(cmd[:, :1000] == 0)
    assert np.all(cmd[2, 1000:2000] == 0) and np.any(cmd[3, 1000:2000] != 0)
    assert np.any(cmd[2, 2000:] != 0)
    assert result.observation_names == OBS[:4] + ("flap4", "flap3")


def test_per_run_schedule_matches_separate_runs():
    model = toy_ase_model()
    gust = harmonic(n_t=1500)
    sched = np.stack([np.zeros(1500, int), np.full(1500, OFF)])
    both = simulate(model, StaticGain(GAIN), np.stack([gust, gust]), schedule=sched).output("Mx")
    closed = simulate(model, StaticGain(GAIN), gust).output("Mx")[0]
    open_ = simulate(model, None, gust).output("Mx")[0]
    np.testing.assert_allclose(both[0], closed, atol=1e-9 * np.abs(closed).max())
    np.testing.assert_allclose(both[1], open_, atol=1e-9 * np.abs(open_).max())


def test_rate_limit_event_is_applied_at_its_time():
    model = toy_ase_model()
    bank = FirstOrderBank(0.011, model.dt, n_runs=1)
    seen = []
    event = rate_limit_event(0.5, "flap4", np.deg2rad(400.0))
    probe = (0.5, lambda b: seen.append(float(np.array(b.rate_limit_rads)[3])))
    simulate(model, StaticGain(GAIN), harmonic(n_t=1000), actuators=bank, actuator_events=[event, probe])
    np.testing.assert_allclose(bank.rate_limit_rads[3], np.deg2rad(400.0))
    assert np.isinf(bank.rate_limit_rads[:3]).all()
    assert seen == [pytest.approx(np.deg2rad(400.0))]


def test_sensor_bank_sees_only_accelerometers():
    class Recorder:
        def __init__(self):
            self.shapes = []

        def step(self, values):
            self.shapes.append(values.shape)
            return values + 1.0

    ctrl = StaticGain(GAIN)
    assert measured_accelerometers([ctrl]) == OBS[:4]
    rec = Recorder()
    model = toy_ase_model()
    result = simulate(model, ctrl, harmonic(n_t=100), sensors=rec)
    assert set(rec.shapes) == {(1, 4)}
    ideal = simulate(model, StaticGain([[0, 0, 0, 0, 0]]), harmonic(n_t=100), outputs=("acc_4a",))
    shifted = simulate(model, StaticGain([[0, 0, 0, 0, 0]]), harmonic(n_t=100), sensors=Recorder())
    np.testing.assert_allclose(shifted.observations[0, 0], ideal.observations[0, 0] + 1.0)
    assert np.all(shifted.observations[0, 4] == ideal.observations[0, 4])


def test_controller_with_slower_sampling_holds_its_command():
    model = toy_ase_model()
    ctrl = StaticGain(GAIN, dt=2e-3)
    result = simulate(model, ctrl, harmonic(n_t=200))
    cmd = result.flap_commands[0, 3]
    np.testing.assert_array_equal(cmd[1::2], cmd[0::2])
    assert ctrl.calls == 100


def test_switching_off_between_updates_of_a_slower_controller_zeroes_the_command():
    # a 2 ms controller switched off at an odd sample: the command is zero from that sample, not held to the next
    # update (the same rule for one controller as for several)
    model = toy_ase_model()
    on = np.arange(200) < 101
    single = simulate(model, StaticGain(GAIN, dt=2e-3), harmonic(n_t=200), schedule=on).flap_commands[0, 3]
    assert single[100] != 0 and single[99] == single[98]  # held between updates while on
    assert np.all(single[101:] == 0)
    sequential = simulate(model, [StaticGain(GAIN, dt=2e-3), StaticGain(GAIN)], harmonic(n_t=200),
                          schedule=np.where(on, 0, OFF)).flap_commands[0, 3]
    np.testing.assert_array_equal(single, sequential)


def test_defective_plant_uses_dense_fallback():
    # A chain of identical poles (a delay-like gust model) is not diagonalisable.
    A = np.array([[-50.0, 1.0, 0.0], [0.0, -50.0, 1.0], [0.0, 0.0, -50.0]])
    B = np.array([[0.0], [0.0], [50.0]])
    Ad, Bd = discretise_zoh(A, B, 1e-3)
    base = toy_ase_model()
    model = ASEModel(A=A, B=np.hstack([B, np.zeros((3, 4))]), C=np.eye(3)[:1], D=np.zeros((1, 5)),
                     Ad=Ad, Bd=np.hstack([Bd, np.zeros((3, 4))]), dt=1e-3, states=("g1", "g2", "g3"),
                     inputs=base.inputs, outputs=("Mx",), input_units=base.input_units, output_units=("N m",),
                     state_groups=("gust",) * 3, airspeed=30.0)
    real = modal_realisation(model, ("gust_angle",), ("Mx",))
    assert isinstance(real, DenseRealisation)
    y = simulate(model, None, np.ones(400)).output("Mx")[0]
    assert y[-1] == pytest.approx(1.0 / 2500.0, rel=1e-3)  # DC gain C (-A)^-1 B
