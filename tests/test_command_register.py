"""A SAC actor with a command register (``train.observation.command_history``): the training simulator observes
the policy's own last actions, the exported actor keeps them as its state in every engine and deployment form,
and its linearisation is the dynamic controller the implementation loop is analysed with.

- the simulator's register holds the last N clipped actions, newest first, and is cleared at a reset;
- NumPy actor, compiled engine, ONNX, C and the MLflow model agree on a whole run, not only one call;
- the actor's state space (register states) in the linear implementation loop equals a small-amplitude engine
  run sample by sample, and its poles differ from the memoryless Jacobian's (the register is seen).
"""

from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import pytest

from pipeline.control.env import training_plant
from pipeline.control.policy import odd_policy_layers
from pipeline.control.simulator import BatchedGLASimulator
from pipeline.control.task import GLATask, RewardWeights
from pipeline.model.toy import toy_ase_model
from pipeline.sim import stability
from pipeline.sim.actuators import ActuatorParams
from pipeline.sim.controllers import SACNumpyActor, load_controller
from pipeline.sim.engine import simulate
from pipeline.sim.implementation import ImplementationPlant

OBS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")
CMD = ("flap4_cmd",)
SCALE = np.array([10.0, 10.0, 10.0, 10.0, np.radians(10.0)])
HISTORY = 4


def _actor(history=HISTORY, hidden=(24, 12), seed=3, weight=0.6, odd=False, dt=1e-3) -> SACNumpyActor:
    rng = np.random.default_rng(seed)
    sizes = [len(OBS) + history * len(CMD), *hidden, len(CMD)]
    layers = [(rng.normal(0.0, weight, (a, b)), rng.normal(0.0, 0.1, b)) for a, b in zip(sizes[:-1], sizes[1:])]
    if odd:
        layers = odd_policy_layers(layers)
    return SACNumpyActor(layers, SCALE, np.radians(10.0), OBS, CMD, dt, history)


def _task(history: int, n_steps: int, dt: float) -> GLATask:
    return GLATask(sensors=OBS[:4], flaps=("flap4",), acceleration_scale=10.0, flap_scale=np.radians(10.0),
                   max_deflection=np.radians(10.0), reward=RewardWeights(0.1, 0.1, 0.1),
                   gust=np.zeros(n_steps), dt=dt, command_history=history)


def test_the_simulator_observes_the_last_actions_newest_first_and_clears_them_at_a_reset():
    model = toy_ase_model()
    task = _task(3, 5, model.dt)
    assert task.register_names == ("flap4_cmd[k-1]", "flap4_cmd[k-2]", "flap4_cmd[k-3]")
    assert task.n_observations == len(OBS) + 3
    sim = BatchedGLASimulator([training_plant(model, task)], task, n_copies=2)
    obs = sim.reset()
    assert obs.shape == (2, len(OBS) + 3) and np.all(obs[:, len(OBS):] == 0.0)
    actions = [np.array([[0.1], [-0.2]]), np.array([[0.3], [2.0]]), np.array([[-0.5], [0.0]])]
    for a in actions:
        result = sim.step(a)
    np.testing.assert_array_equal(result.observation[:, len(OBS):], [[-0.5, 0.3, 0.1], [0.0, 1.0, -0.2]])
    for _ in range(2):                                   # the episode (5 steps) ends: both copies restart empty
        result = sim.step(np.array([[0.7], [0.7]]))
    assert result.done.all()
    np.testing.assert_array_equal(result.terminal_observation[:, len(OBS):], [[0.7, 0.7, -0.5], [0.7, 0.7, 0.0]])
    np.testing.assert_array_equal(result.observation[:, len(OBS):], 0.0)


def test_an_actor_without_room_for_its_register_is_refused():
    rng = np.random.default_rng(0)
    layers = [(rng.normal(size=(len(OBS), 4)), np.zeros(4)), (rng.normal(size=(4, 1)), np.zeros(1))]
    with pytest.raises(ValueError, match="command register 9"):
        SACNumpyActor(layers, SCALE, 0.1, OBS, CMD, 1e-3, command_history=4)


def _gust(n=3000, dt=1e-3, amplitude=np.radians(0.5)):
    t = np.arange(n) * dt
    return amplitude * np.sin(2 * np.pi * 8.6 * t) * (t < 1.5)


def test_numpy_and_compiled_engines_run_the_register_alike_and_a_saved_actor_keeps_it(tmp_path):
    model = toy_ase_model()
    actor = _actor()
    gust = np.stack([_gust(), -0.6 * _gust()])
    numpy_run = simulate(model, actor, gust, outputs=("Mx", "flap4"), engine="numpy")
    compiled_run = simulate(model, actor, gust, outputs=("Mx", "flap4"), engine="compiled")
    for name in ("Mx", "flap4"):
        a, b = numpy_run.output(name), compiled_run.output(name)
        assert np.abs(a - b).max() <= 1e-5 * np.abs(a).max(), name
    actor.save(tmp_path / "actor.npz")
    loaded = load_controller(tmp_path / "actor.npz")
    assert loaded.command_history == HISTORY
    reloaded_run = simulate(model, loaded, gust, outputs=("Mx",), engine="numpy")
    np.testing.assert_array_equal(reloaded_run.output("Mx"), numpy_run.output("Mx"))


def test_the_register_changes_what_the_actor_commands():
    actor = _actor()
    actor.reset(1)
    obs = np.tile(np.array([[1.0, -0.5, 2.0, 0.3, 0.01]]), (6, 1))
    with_register = np.vstack([actor(obs[k:k + 1]) for k in range(6)])
    assert np.ptp(with_register) > 1e-3             # constant input, changing output: the register is state


def test_the_register_actors_state_space_is_the_small_amplitude_engine_loop():
    """A one-layer (tanh-linear) register actor: its state space in the linear implementation loop equals the
    engine at small amplitude to float32 round-off, sample by sample."""
    model = toy_ase_model(airspeed=30.0)
    rng = np.random.default_rng(5)
    W = np.vstack([rng.normal(0.0, 0.02, (4, 1)), [[-0.5]], rng.normal(0.0, 0.3, (HISTORY, 1))])
    actor = SACNumpyActor([(W, np.zeros(1))], SCALE, np.radians(10.0), OBS, CMD, model.dt, HISTORY)
    chain = ActuatorParams(time_constant_s=np.full(4, 0.0104), dead_time_s=np.full(4, 0.006),
                           scaling=np.full(4, 0.993))
    plant = ImplementationPlant(actuators=chain, sensor_delay_s=0.003, sensor_noise_ms2=0.0)
    ss, u0 = stability.linearised_controller(actor, np.array([1e-3] * 4 + [1e-5]))
    assert ss[0].shape == (HISTORY, HISTORY) and np.all(u0 == 0.0)
    gust = _gust(amplitude=1e-5)
    r = plant.simulate(model, actor, gust[None], outputs=("Mx", "flap4"))
    loop = plant.loop_model(model)
    iy, iu = loop.output_index(list(OBS)), loop.input_index(list(CMD))
    iw, io = loop.input_index("gust_angle"), loop.output_index(["Mx", "flap4"])
    A, B, C, D = ss
    x, xc = np.zeros(loop.n_states), np.zeros(HISTORY)
    linear = np.empty((2, gust.size))
    for k, w in enumerate(gust):
        u = np.zeros(len(loop.inputs))
        u[iw] = w
        y = loop.C[iy] @ x + loop.D[iy] @ u
        u[iu] = C @ xc + D @ y
        xc = A @ xc + B @ y
        linear[:, k] = loop.C[io] @ x + loop.D[io] @ u
        x = loop.Ad @ x + loop.Bd @ u
    for i, name in enumerate(("Mx", "flap4")):
        engine = r.output(name)[0]
        assert np.abs(engine).max() > 0.0
        assert np.abs(engine - linear[i]).max() <= 1e-5 * np.abs(engine).max(), name


def test_the_linear_loop_sees_the_register():
    """The closed-loop poles with the register's states are not those of the memoryless part alone."""
    model = toy_ase_model(airspeed=30.0)
    actor = _actor(odd=True)
    steps = np.array([1e-3] * 4 + [1e-5])
    ss, _ = stability.linearised_controller(actor, steps)
    K, _ = stability.policy_jacobian(actor, steps)
    np.testing.assert_allclose(ss[3], K, rtol=1e-3, atol=1e-9)     # the direct part is the Jacobian
    with_register = stability.spectral_radius(stability.closed_loop_matrix(model, OBS, CMD, ss))
    direct_only = stability.spectral_radius(stability.closed_loop_matrix(model, OBS, CMD, K))
    assert abs(with_register - direct_only) > 1e-4


def _run_rows(step, obs):
    return np.vstack([step(obs[k]) for k in range(len(obs))])


@pytest.mark.parametrize("history, with_filter", [(HISTORY, False), (HISTORY, True), (0, True)],
                         ids=["register", "register_and_filter", "filter"])
def test_onnx_c_and_pyfunc_forms_carry_the_controller_states(history, with_filter, tmp_path):
    import onnxruntime

    from pipeline.control import deploy

    base = _actor(history=history, odd=True, weight=1.5)
    actor = SACNumpyActor(base.layers, SCALE, base.max_deflection, OBS, CMD, base.dt, history,
                          _notch() if with_filter else None)
    rng = np.random.default_rng(2)
    obs = rng.standard_normal((400, len(OBS))) * SCALE * 2.0
    actor.reset(1)
    expected = _run_rows(lambda o: actor(o[None])[0], obs)
    # float32 round-off that differs between the forms' arithmetic is fed back through the register: a dynamic
    # controller agrees to a few 1e-6 rad over a run, not to one call's 1e-7
    tol = 2e-5
    assert np.abs(expected).max() > 0.5 * actor.max_deflection

    session = onnxruntime.InferenceSession(str(deploy.save_onnx(actor, tmp_path / "a.onnx")),
                                           providers=["CPUExecutionProvider"])
    state_names = ["command_register"] * bool(history) + ["filter_state"] * with_filter
    assert [i.name for i in session.get_inputs()] == ["observation", *state_names]
    states = {i.name: np.zeros((1, i.shape[1])) for i in session.get_inputs()[1:]}
    onnx_rows = []
    for o in obs:
        command, *updated = session.run(None, {"observation": o[None], **states})
        states = dict(zip(states, updated))
        onnx_rows.append(command[0])
    np.testing.assert_allclose(np.array(onnx_rows), expected, atol=tol, rtol=0)

    header, source = deploy.save_c(actor, tmp_path, "gla_reg")
    assert f"#define GLA_REG_N_REGISTER {history}" in header.read_text()
    library = tmp_path / "libgla_reg.so"
    subprocess.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-shared", "-fPIC",
                    "-o", str(library), str(source), "-lm"], check=True, cwd=tmp_path)
    lib = ctypes.CDLL(str(library))
    lib.gla_reg_step.restype = None
    lib.gla_reg_step.argtypes = [np.ctypeslib.ndpointer(np.float64, flags="C")] * 2

    def c_step(o):
        out = np.empty(len(CMD))
        lib.gla_reg_step(np.ascontiguousarray(o), out)
        return out

    np.testing.assert_allclose(_run_rows(c_step, obs), expected, atol=tol, rtol=0)
    lib.gla_reg_reset()                                  # a second run from rest gives the same commands
    np.testing.assert_allclose(_run_rows(c_step, obs[:50]), expected[:50], atol=tol, rtol=0)

    import importlib.util
    import types

    spec = importlib.util.spec_from_file_location("pyfunc_policy", deploy.__file__.replace("deploy.py",
                                                                                           "pyfunc_policy.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    model = module.GLAPolicyModel()
    model.load_context(types.SimpleNamespace(artifacts={"onnx": str(tmp_path / "a.onnx")}))
    got = model.predict(None, obs)
    np.testing.assert_allclose(got.to_numpy(), expected, atol=tol, rtol=0)


# ---- the command filter (train.command_filter) ---------------------------------------------------------------

def _notch(dt=1e-3):
    from pipeline.sim.filters import design_command_filter

    return design_command_filter("notch", 40.0, 0.7, 2, dt)


def test_a_notch_command_filter_removes_its_frequency_and_keeps_the_load_band():
    f = _notch()
    gain = np.abs(f.frequency_response(np.array([0.0, 8.6, 40.0])))
    assert abs(gain[0] - 1.0) < 1e-9 and 0.94 < gain[1] < 0.96 and gain[2] < 1e-6  # Q 0.7: -0.44 dB at 8.6 Hz
    A, B, C, D = f.channels(2)
    assert A.shape == (2 * f.n_states, 2 * f.n_states) and B.shape == (2 * f.n_states, 2) and D.shape == (2, 2)


@pytest.mark.parametrize("history", [0, HISTORY])
def test_an_actor_with_a_command_filter_runs_alike_in_both_engines_and_its_state_space_is_the_engine(history,
                                                                                                      tmp_path):
    model = toy_ase_model(airspeed=30.0)
    base = _actor(history=history)
    actor = SACNumpyActor(base.layers, SCALE, base.max_deflection, OBS, CMD, model.dt, history, _notch(model.dt))
    gust = np.stack([_gust(), -0.6 * _gust()])
    a = simulate(model, actor, gust, outputs=("Mx", "flap4"), engine="numpy").output("Mx")
    b = simulate(model, actor, gust, outputs=("Mx", "flap4"), engine="compiled").output("Mx")
    assert np.abs(a - b).max() <= 1e-5 * np.abs(a).max()
    plain = SACNumpyActor(base.layers, SCALE, base.max_deflection, OBS, CMD, model.dt, history)
    c = simulate(model, plain, gust, outputs=("Mx",), engine="compiled").output("Mx")
    assert np.abs(a - c).max() > 1e-3 * np.abs(a).max()          # the filter is in the loop
    actor.save(tmp_path / "f.npz")
    loaded = load_controller(tmp_path / "f.npz")
    assert loaded.command_filter.description == "notch 40 Hz, Q 0.7"
    np.testing.assert_array_equal(simulate(model, loaded, gust, outputs=("Mx",), engine="numpy").output("Mx"), a)
    # the series state space: the filter's frequency response times the static network's Jacobian
    if history == 0:
        steps = np.array([1e-3] * 4 + [1e-5])
        ss, _ = stability.linearised_controller(actor, steps)
        K, _ = stability.policy_jacobian(plain, steps)
        freqs = np.array([2.0, 8.6, 40.0, 100.0])
        got = stability.controller_response(ss, freqs, model.dt)[:, 0, :]
        np.testing.assert_allclose(got, actor.command_filter.frequency_response(freqs)[:, None] * K[0],
                                   rtol=1e-6, atol=1e-12)


def test_the_latency_stage_times_a_dynamic_actor(tmp_path):
    """``policy_latency`` feeds every state input of the ONNX form (the register and the filter's)."""
    from pipeline.control import deploy
    from pipeline.control.latency import actor_latency

    base = _actor()
    actor = SACNumpyActor(base.layers, SCALE, base.max_deflection, OBS, CMD, base.dt, HISTORY, _notch())
    actor.save(tmp_path / "actor_numpy.npz")
    deploy.save_onnx(actor, tmp_path / "actor.onnx")
    times = actor_latency(tmp_path)
    assert times["numpy_us"] > 0.0 and times["onnxruntime_us"] > 0.0
