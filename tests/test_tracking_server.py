"""A real MLflow tracking server (``mlflow server`` on a local port), not a mocked one: the train stage logs
its run, artifacts and registered model there, and the registered model predicts as the exported actor.

Slow (~30-60 s: the server starts in a subprocess): ``python -m pytest -q -m slow tests/test_tracking_server.py``.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest

from pipeline.config import compose_config
from pipeline.model.toy import toy_ase_model
from pipeline.sim.controllers import load_controller

from test_train import TINY

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server(tmp_path):
    port = _free_port()
    uri = f"http://127.0.0.1:{port}"
    process = subprocess.Popen(
        [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port), "--workers", "1",
         "--backend-store-uri", f"sqlite:///{tmp_path / 'server.db'}",
         "--artifacts-destination", str(tmp_path / "server-artifacts")],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120.0
        while True:
            try:
                with urllib.request.urlopen(f"{uri}/health", timeout=2) as response:
                    if response.status == 200:
                        break
            except OSError:
                pass
            if process.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"mlflow server did not come up (exit status {process.poll()})")
            time.sleep(0.5)
        yield uri, tmp_path / "server-artifacts"
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_train_stage_logs_to_a_tracking_server_and_registers_a_model_that_predicts_as_the_actor(
        server, tmp_path, monkeypatch):
    import mlflow

    from pipeline.control.train import run_stage

    uri, server_artifacts = server
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    cfg = compose_config(TINY + [f"paths.policies={tmp_path / 'policies'}", f"paths.metrics={tmp_path / 'metrics'}",
                                 f"paths.plots={tmp_path / 'plots'}", f"paths.models={tmp_path / 'models'}",
                                 f"train.mlflow_artifacts={tmp_path / 'local-artifacts'}"])
    run_stage(cfg, "flap4", [toy_ase_model()], params_file=None)   # (no data/models of a pipeline run checked)

    mlflow.set_tracking_uri(uri)
    client = mlflow.MlflowClient()
    runs = mlflow.search_runs(experiment_names=[str(cfg.mlflow.experiment)], output_format="list")
    assert len(runs) == 1 and runs[0].info.status == "FINISHED"
    run = runs[0]
    # the server's own artifact store, not the local mlflow_artifacts folder
    assert run.info.artifact_uri.startswith("mlflow-artifacts:")
    assert not (tmp_path / "local-artifacts").exists()
    artifacts = {a.path for a in client.list_artifacts(run.info.run_id, "policy")}
    assert {"policy/actor.onnx", "policy/actor_numpy.npz"} <= artifacts
    assert any(server_artifacts.rglob("actor.onnx"))
    # the registered model, loaded back through the server, predicts as the exported NumPy actor
    (version,) = client.search_model_versions("name = 'gla-flap4'")
    assert version.run_id == run.info.run_id
    actor = load_controller(tmp_path / "policies" / "flap4" / "actor_numpy.npz")
    obs = np.random.default_rng(0).standard_normal((50, len(actor.observation_names))) * actor.observation_scale
    import pandas as pd

    got = mlflow.pyfunc.load_model("models:/gla-flap4/latest").predict(
        pd.DataFrame(obs, columns=list(actor.observation_names)))
    np.testing.assert_allclose(got.to_numpy(), actor(obs), atol=1e-6, rtol=0)
