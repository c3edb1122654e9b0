"""Exported actors (NumPy controller file) equal SB3's deterministic prediction; saved files are reproducible.
The deployment forms (ONNX, C, MLflow model) are tested in ``test_deploy.py``."""

import numpy as np
import pytest
import torch as th

from pipeline.config import compose_config, training_settings
from pipeline.sim.controller import Controller
from pipeline.sim.controllers import load_controller
from pipeline.control.env import GLAVecEnv, training_plant
from pipeline.control.deploy import c_sources, save_onnx
from pipeline.control.export import machine_independent_system_info, numpy_actor_from_sb3, save_sb3_model
from pipeline.sim.controllers import SACNumpyActor
from pipeline.control.task import task_for
from pipeline.control.training import build_agent, schedule_from_config
from pipeline.model.toy import toy_ase_model


@pytest.fixture(scope="module", params=[False, True], ids=["plain_actor", "odd_actor"])
def agent_and_task(request):
    """An untrained agent with randomised weights (export must not depend on training); plain and odd actor."""
    th.set_num_threads(1)
    cfg = compose_config(["train=sac_paper", "gust.chirp.sweep_s=0.25", "gust.chirp.duration_s=0.3", "train.schedule.n_envs=2",
                          f"train.sac.odd_actor={str(request.param).lower()}"])
    model = toy_ase_model()
    task = task_for(training_settings(cfg), model.dt, "flaps234")
    env = GLAVecEnv([training_plant(model, task)], task, 2)
    agent = build_agent(cfg.train, env, schedule_from_config(cfg.train), seed=5)
    with th.no_grad():  # larger weights than the initialisation, so that tanh saturation is exercised too
        for p in agent.actor.parameters():
            p.mul_(3.0)
    return agent, task


def _random_physical_observations(task, n=500):
    rng = np.random.default_rng(0)
    return rng.standard_normal((n, len(task.observation_names))) * task.observation_scale * 2.0


def test_numpy_actor_equals_sb3_predict(agent_and_task, tmp_path):
    agent, task = agent_and_task
    obs = _random_physical_observations(task)
    expected, _ = agent.predict((obs / task.observation_scale).astype(np.float32), deterministic=True)
    actor = numpy_actor_from_sb3(agent, task.observation_scale, task.max_deflection, task.observation_names,
                                 task.command_names, task.dt)
    actor.save(tmp_path / "actor.npz")
    loaded = load_controller(tmp_path / "actor.npz")
    assert isinstance(loaded, SACNumpyActor) and isinstance(loaded, Controller)
    assert loaded.observation_names == task.observation_names
    assert loaded.command_names == ("flap2_cmd", "flap3_cmd", "flap4_cmd")
    # SB3 predicts in float32 (eps 1.2e-7), the NumPy actor in float64: ~10 roundings of order-1 values per
    # output through three layers, doubled by the odd actor's (g(o) - g(-o)) / 2, give up to ~1e-6 (measured
    # 1.01e-6 with PyTorch's AVX2 kernels, pipeline/numerics.py); 2e-6 still catches any wrong weight or layer
    for form in (actor, loaded):
        np.testing.assert_allclose(form(obs) / task.max_deflection, expected, atol=2e-6, rtol=0)
    assert np.abs(expected).max() > 0.9  # the check covers the saturated range


def test_saved_policy_files_have_the_same_bytes_every_time(agent_and_task, tmp_path):
    """The same trained model gives the same actor.onnx, C sources and sac_model.zip bytes (DVC hashes the
    policy folder)."""
    import time
    import zipfile

    agent, task = agent_and_task
    actor = numpy_actor_from_sb3(agent, task.observation_scale, task.max_deflection, task.observation_names,
                                 task.command_names, task.dt)
    save_onnx(actor, tmp_path / "actor.onnx")
    first = (tmp_path / "actor.onnx").read_bytes()
    save_onnx(numpy_actor_from_sb3(agent, task.observation_scale, task.max_deflection, task.observation_names,
                                   task.command_names, task.dt), tmp_path / "actor.onnx")
    assert (tmp_path / "actor.onnx").read_bytes() == first
    assert c_sources(actor) == c_sources(numpy_actor_from_sb3(agent, task.observation_scale, task.max_deflection,
                                                              task.observation_names, task.command_names, task.dt))

    save_sb3_model(agent, tmp_path / "sac_model.zip")
    first = (tmp_path / "sac_model.zip").read_bytes()
    agent.start_time = time.time_ns()                    # what a later `learn` call would have set
    save_sb3_model(agent, tmp_path / "sac_model.zip")
    assert (tmp_path / "sac_model.zip").read_bytes() == first
    with zipfile.ZipFile(tmp_path / "sac_model.zip") as archive:   # no memory address, which differs by process
        assert b" at 0x" not in archive.read("data") and b"GLASACPolicy" in archive.read("data")
        info = archive.read("system_info.txt").decode()             # nor anything of the machine
    import platform

    assert platform.release() not in info and "OS:" not in info and "GPU" not in info
    assert info.splitlines()[0] == f"- Python: {platform.python_version_tuple()[0]}.{platform.python_version_tuple()[1]}"
    assert "- PyTorch: " + th.__version__.split("+")[0] in info
    assert machine_independent_system_info("- OS: Linux-6.1-x86_64 #1 SMP\n- PyTorch: 2.13.0+cu121\n"
                                           "- GPU Enabled: True\n- OpenAI Gym: 0.26.2\n") == "- PyTorch: 2.13.0\n"

    loaded = type(agent).load(tmp_path / "sac_model.zip", device="cpu")
    obs = (_random_physical_observations(task, n=50) / task.observation_scale).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], agent.predict(obs, deterministic=True)[0])


def test_odd_actor_is_odd_and_commands_nothing_at_rest(agent_and_task):
    agent, task = agent_and_task
    if not agent.actor.odd_mean:
        pytest.skip("plain actor")
    obs = _random_physical_observations(task, n=50)
    actor = numpy_actor_from_sb3(agent, task.observation_scale, task.max_deflection, task.observation_names,
                                 task.command_names, task.dt)
    np.testing.assert_allclose(actor(-obs), -actor(obs), atol=1e-6, rtol=0)
    assert np.abs(actor(np.zeros((1, len(task.observation_names))))).max() < 1e-7  # float32 round-off [rad]
    assert len(actor.layers[0][1]) == 2 * 64  # the equivalent plain network is twice as wide


def test_numpy_actor_takes_one_observation_and_returns_radians(agent_and_task):
    agent, task = agent_and_task
    actor = numpy_actor_from_sb3(agent, task.observation_scale, task.max_deflection, task.observation_names,
                                 task.command_names, task.dt)
    command = actor(np.full((1, len(task.observation_names)), 100.0))
    assert command.shape == (1, 3)
    assert np.all(np.abs(command) <= np.deg2rad(10.0) + 1e-12)


class _ConstantCommand:
    """A controller that ignores its measurements and holds one flap command [rad]."""

    observation_names = ("acc_5a",)
    command_names = ("flap4_cmd",)
    dt = 1e-3

    def __init__(self, command: float):
        self.command = command

    def reset(self, n_runs: int) -> None:
        pass

    def __call__(self, obs):
        return np.full((len(obs), 1), self.command)


def test_rest_flap_offset_is_the_steady_deflection_without_gust():
    from pipeline.control.evaluation import rest_flap_offset
    from pipeline.model.toy import toy_ase_model

    model = toy_ase_model()
    # The model's first-order actuator settles on the held command within the 5 s.
    assert rest_flap_offset(model, _ConstantCommand(np.deg2rad(2.0))) == pytest.approx(np.deg2rad(2.0), rel=1e-3)
    assert rest_flap_offset(model, _ConstantCommand(0.0)) == 0.0
