"""Deployment formats (ONNX, C99, MLflow pyfunc) compute what the NumPy actor and SB3's ``predict`` compute."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch as th

from pipeline.config import compose_config, training_settings
from pipeline.control import deploy
from pipeline.control.env import GLAVecEnv, training_plant
from pipeline.control.export import numpy_actor_from_sb3
from pipeline.control.task import task_for
from pipeline.control.training import build_agent, schedule_from_config
from pipeline.model.toy import toy_ase_model

N_OBS = 1000
TOL_RAD = 1e-6


@pytest.fixture(scope="module", params=[("flap4", False), ("flaps234", True)], ids=["flap4", "flaps234_odd"])
def agent_actor(request):
    """An untrained agent with enlarged random weights (tanh saturation exercised) and its NumPy actor."""
    actuator_set, odd = request.param
    th.set_num_threads(1)
    cfg = compose_config(["train=sac_paper", "gust.chirp.sweep_s=0.25", "gust.chirp.duration_s=0.3", "train.schedule.n_envs=2",
                          f"train.sac.odd_actor={str(odd).lower()}"])
    model = toy_ase_model()
    task = task_for(training_settings(cfg), model.dt, actuator_set)
    env = GLAVecEnv([training_plant(model, task)], task, 2)
    agent = build_agent(cfg.train, env, schedule_from_config(cfg.train), seed=5)
    with th.no_grad():
        for p in agent.actor.parameters():
            p.mul_(3.0)
    actor = numpy_actor_from_sb3(agent, task.observation_scale, task.max_deflection, task.observation_names,
                                 task.command_names, task.dt)
    return actuator_set, agent, actor


def _observations(actor, n=N_OBS, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, len(actor.observation_names))) * actor.observation_scale * 2.0


def test_onnx_actor_equals_numpy_actor_and_sb3_predict(agent_actor, tmp_path):
    import onnx
    import onnxruntime

    _, agent, actor = agent_actor
    path = deploy.save_onnx(actor, tmp_path / "actor.onnx")
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    obs = _observations(actor)
    (got,) = session.run(None, {"observation": obs})
    assert got.dtype == np.float64 and got.shape == (N_OBS, len(actor.command_names))
    np.testing.assert_allclose(got, actor(obs), atol=TOL_RAD, rtol=0)
    sb3, _ = agent.predict((obs / actor.observation_scale).astype(np.float32), deterministic=True)
    np.testing.assert_allclose(got, sb3 * actor.max_deflection, atol=TOL_RAD, rtol=0)
    assert np.abs(got).max() > 0.9 * actor.max_deflection          # the saturated range is covered
    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert props["observation_names"].split(",") == list(actor.observation_names)
    assert props["command_units"].split(",") == ["rad"] * len(actor.command_names)
    assert props["observation_units"].split(",")[0] == "m/s^2"


_SAVE_ONNX = """
import sys
import numpy as np
from pipeline.control.deploy import save_onnx
from pipeline.sim.controllers import SACNumpyActor
rng = np.random.default_rng(0)
layers = [(rng.standard_normal((5, 16)), rng.standard_normal(16)), (rng.standard_normal((16, 2)), rng.standard_normal(2))]
save_onnx(SACNumpyActor(layers, np.ones(5), 0.17, ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4"),
                        ("flap3_cmd", "flap4_cmd"), 1e-3), sys.argv[1])
"""


def test_onnx_bytes_are_the_same_in_every_process(tmp_path):
    files = []
    for hash_seed in ("1", "2"):
        files.append(tmp_path / f"actor_{hash_seed}.onnx")
        subprocess.run([sys.executable, "-c", _SAVE_ONNX, str(files[-1])], check=True,
                       env={**os.environ, "PYTHONHASHSEED": hash_seed})
    assert files[0].read_bytes() == files[1].read_bytes()


def _c_compiler() -> str:
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "no C compiler (cc/gcc) on PATH: .ci/run installs gcc where it is missing"
    return compiler


def test_c_export_compiles_without_warnings_and_equals_the_numpy_actor(agent_actor, tmp_path):
    actuator_set, _, actor = agent_actor
    name = f"gla_{actuator_set}"
    header, source = deploy.save_c(actor, tmp_path, name)
    library = tmp_path / f"lib{name}.so"
    subprocess.run([_c_compiler(), "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-shared", "-fPIC",
                    "-o", str(library), str(source), "-lm"], check=True, cwd=tmp_path)
    n_obs, n_cmd = len(actor.observation_names), len(actor.command_names)
    assert f"#define {name.upper()}_N_OBSERVATIONS {n_obs}" in header.read_text()
    step = getattr(ctypes.CDLL(str(library)), f"{name}_step")
    step.restype = None
    step.argtypes = [np.ctypeslib.ndpointer(np.float64, flags="C"), np.ctypeslib.ndpointer(np.float64, flags="C")]
    obs = _observations(actor, seed=1)
    got = np.empty((N_OBS, n_cmd))
    for k in range(N_OBS):
        out = np.empty(n_cmd)
        step(np.ascontiguousarray(obs[k]), out)
        got[k] = out
    np.testing.assert_allclose(got, actor(obs), atol=TOL_RAD, rtol=0)
    assert np.abs(got).max() > 0.9 * actor.max_deflection
    assert deploy.c_sources(actor, name) == {header.name: header.read_text(), source.name: source.read_text()}


def test_registered_pyfunc_model_predicts_what_the_numpy_actor_does(agent_actor, tmp_path):
    import mlflow
    import pandas as pd

    actuator_set, _, actor = agent_actor
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    experiment = mlflow.create_experiment("deploy-test", artifact_location=(tmp_path / "artifacts").as_uri())
    onnx_path = deploy.save_onnx(actor, tmp_path / "actor.onnx")
    with mlflow.start_run(experiment_id=experiment):
        info = deploy.log_policy_model(actor, onnx_path, actuator_set, tags={"config_hash": "abc"})
    assert info.registered_model_version == 1
    model = mlflow.pyfunc.load_model(f"models:/gla-{actuator_set}/latest")
    signature = model.metadata.signature
    assert signature.inputs.input_names() == list(actor.observation_names)
    assert signature.outputs.input_names() == list(actor.command_names)
    assert model.metadata.metadata["command_units"] == {n: "rad" for n in actor.command_names}
    obs = _observations(actor, seed=2)
    got = model.predict(pd.DataFrame(obs, columns=list(actor.observation_names)))
    assert list(got.columns) == list(actor.command_names)
    np.testing.assert_allclose(got.to_numpy(), actor(obs), atol=TOL_RAD, rtol=0)
