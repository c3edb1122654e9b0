"""The registry's meaning (pipeline/control/registry.py): tagged versions, and ``@champion`` only from a workspace
``dvc repro`` on a clean commit, whatever experiments and sweeps register after it."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from pipeline.control import deploy, registry
from pipeline.sim.controllers import SACNumpyActor

OBS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")
REPRO = {"stage": "train", "dvc.stage": "train@flap4", "dvc.executor": "none", "config_hash": "c0ffee",
         "mlflow.source.git.commit": "abc123", "seed": "0", "actuator_set": "flap4"}
TEMP_EXP = {**REPRO, "dvc.exp.name": "bushy-ruff", "dvc.executor": "tempdir"}
SWEEP = {"stage": "train", "sweep": "13-56-18", "sweep_job": "1", "dvc.executor": "none", "actuator_set": "flap4"}


def test_only_a_clean_workspace_repro_is_champion():
    assert registry.alias_for(REPRO, clean=True)[0] == registry.CHAMPION
    assert registry.alias_for(REPRO, clean=False)[0] is None
    assert registry.alias_for(TEMP_EXP, clean=True)[0] == "exp-bushy-ruff"
    assert registry.alias_for({**TEMP_EXP, "dvc.executor": "workspace"}, clean=True)[0] == "exp-bushy-ruff"
    assert registry.alias_for(SWEEP, clean=True)[0] is None
    assert registry.alias_for({"stage": "train", "dvc.executor": "none"}, clean=True)[0] is None   # direct run


def test_sources_clean_sees_an_edited_or_new_source_file(tmp_path):
    git = ["git", "-C", str(tmp_path), "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (tmp_path / "pipeline").mkdir()
    (tmp_path / "pipeline" / "a.py").write_text("x = 1\n")
    (tmp_path / "metrics").mkdir()
    (tmp_path / "metrics" / "m.json").write_text("{}\n")
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-qm", "c"], check=True)
    assert registry.sources_clean(tmp_path)
    (tmp_path / "metrics" / "m.json").write_text('{"a": 1}\n')     # outputs change during a repro: still clean
    assert registry.sources_clean(tmp_path)
    (tmp_path / "pipeline" / "b.py").write_text("y = 2\n")
    assert not registry.sources_clean(tmp_path)
    (tmp_path / "pipeline" / "b.py").unlink()
    (tmp_path / "pipeline" / "a.py").write_text("x = 2\n")
    assert not registry.sources_clean(tmp_path)
    assert not registry.sources_clean(tmp_path / "no-repo")


def _actor(seed: int) -> SACNumpyActor:
    rng = np.random.default_rng(seed)
    sizes = [len(OBS), 8, 1]
    layers = [(rng.standard_normal((a, b)), rng.standard_normal(b)) for a, b in zip(sizes[:-1], sizes[1:])]
    return SACNumpyActor(layers, np.ones(len(OBS)), np.radians(10.0), list(OBS), ["flap4_cmd"], 1e-3)


def test_champion_is_the_workspace_policy_after_experiments_and_sweeps(tmp_path, monkeypatch):
    """A workspace repro registers version 1 as @champion; a --temp experiment and a sweep job register versions
    2 and 3 after it; ``models:/gla-flap4@champion`` still predicts exactly what the workspace's ONNX policy
    does (bit-identical on 1000 observations), and the versions carry their tags."""
    import mlflow
    import onnxruntime
    import pandas as pd

    monkeypatch.setattr(registry, "sources_clean", lambda root: True)
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    experiment = mlflow.create_experiment("registry-test", artifact_location=(tmp_path / "artifacts").as_uri())
    workspace_onnx = None
    for k, tags in enumerate((REPRO, TEMP_EXP, SWEEP)):
        actor = _actor(k)
        onnx_path = deploy.save_onnx(actor, tmp_path / f"actor{k}.onnx")
        workspace_onnx = workspace_onnx or onnx_path
        with mlflow.start_run(experiment_id=experiment) as run:
            info = deploy.log_policy_model(actor, onnx_path, "flap4")
        registry.tag_and_alias("gla-flap4", info.registered_model_version, tags, gates_passed=k != 1,
                               run_id=run.info.run_id, root=tmp_path)

    client = mlflow.MlflowClient()
    assert str(client.get_model_version_by_alias("gla-flap4", registry.CHAMPION).version) == "1"
    assert str(client.get_model_version_by_alias("gla-flap4", "exp-bushy-ruff").version) == "2"
    tags = client.get_model_version("gla-flap4", "1").tags
    assert {k: tags[k] for k in ("dvc_experiment", "commit", "config_hash", "seed", "gates_passed", "run_kind")
            if k in tags} == {"commit": "abc123", "config_hash": "c0ffee", "seed": "0", "gates_passed": "true",
                              "run_kind": "repro"}
    assert client.get_model_version("gla-flap4", "2").tags["dvc_experiment"] == "bushy-ruff"
    assert client.get_model_version("gla-flap4", "2").tags["gates_passed"] == "false"
    assert client.get_model_version("gla-flap4", "3").tags["run_kind"] == "sweep"
    assert client.get_model_version("gla-flap4", "3").aliases == []

    obs = np.random.default_rng(7).standard_normal((1000, len(OBS))) * 3.0
    champion = mlflow.pyfunc.load_model("models:/gla-flap4@champion")
    got = champion.predict(pd.DataFrame(obs, columns=list(OBS))).to_numpy()
    session = onnxruntime.InferenceSession(str(workspace_onnx), providers=["CPUExecutionProvider"])
    (expected,) = session.run(None, {session.get_inputs()[0].name: obs})
    assert np.array_equal(got, expected)
    latest = mlflow.pyfunc.load_model("models:/gla-flap4/latest").predict(pd.DataFrame(obs, columns=list(OBS)))
    assert not np.array_equal(latest.to_numpy(), expected)      # what the README used to recommend


@pytest.mark.parametrize("name", ["bushy-ruff", "exp/with:odd chars"])
def test_experiment_aliases_are_valid_mlflow_aliases(name):
    alias, _ = registry.alias_for({**TEMP_EXP, "dvc.exp.name": name}, clean=True)
    assert alias.startswith("exp-") and all(c.isalnum() or c in "_-" for c in alias)
