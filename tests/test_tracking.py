"""MLflow tracking: the project's store wherever a stage runs, DVC's context in the tags, experiment commits."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pipeline.config import run_config_hash, run_context
from pipeline.control import tracking


def _cfg(**mlflow):
    return OmegaConf.create({"seed": 3, "mlflow": {"tracking_uri": "sqlite:///mlflow.db", "experiment": "e", **mlflow},
                             "train": {"mlflow_artifacts": "mlartifacts"}, "paths": {"metrics": "metrics"}})


def test_project_root_is_dvc_root_then_above_a_temporary_experiment_copy_then_the_enclosing_project(tmp_path):
    project = tmp_path / "project"
    temp_copy = project / ".dvc" / "tmp" / "exps" / "tmpab12" / "sub"
    (temp_copy / ".dvc").mkdir(parents=True)
    (temp_copy / "dvc.yaml").write_text("stages: {}\n")     # the copy looks like a project of its own
    assert tracking.project_root(temp_copy, {"DVC_ROOT": str(tmp_path / "elsewhere")}) == tmp_path / "elsewhere"
    assert tracking.project_root(temp_copy, {}) == project
    (project / "dvc.yaml").write_text("stages: {}\n")
    assert tracking.project_root(project / "data" / "x", {}) == project
    lonely = tmp_path / "lonely"
    lonely.mkdir()
    assert tracking.project_root(lonely, {}) == tracking.REPO_ROOT


def test_relative_sqlite_store_is_in_the_project_root_and_the_environment_wins(tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.setenv("DVC_ROOT", str(tmp_path))
    assert tracking.tracking_uri(run_context(_cfg()).mlflow) == f"sqlite:///{tmp_path / 'mlflow.db'}"
    assert tracking.artifact_root(run_context(_cfg()).artifacts_dir) == tmp_path / "mlartifacts"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:5000")
    assert tracking.tracking_uri(run_context(_cfg()).mlflow) == "http://127.0.0.1:5000"


def test_a_tracking_server_keeps_its_own_artifact_location(monkeypatch, tmp_path):
    created = {}
    monkeypatch.setattr(tracking.mlflow, "set_tracking_uri", lambda uri: None)
    monkeypatch.setattr(tracking.mlflow, "get_experiment_by_name", lambda name: None)
    monkeypatch.setattr(tracking.mlflow, "set_experiment", lambda experiment_id: None)

    def create(name, artifact_location=None):
        created[name] = artifact_location
        return "1"

    monkeypatch.setattr(tracking.mlflow, "create_experiment", create)
    tracking.use_experiment("https://mlflow.example.invalid", "remote", tmp_path / "mlartifacts")
    tracking.use_experiment(f"sqlite:///{tmp_path / 'm.db'}", "local", tmp_path / "mlartifacts")
    assert created == {"remote": None, "local": (tmp_path / "mlartifacts").as_uri()}


def test_tags_and_name_say_which_stage_experiment_and_commit_made_the_run(tmp_path):
    env = {"DVC_STAGE": "train@flap4", "DVC_EXP_NAME": "my-exp", "DVC_EXP_BASELINE_REV": "a" * 40}
    temp_copy = tmp_path / ".dvc" / "tmp" / "exps" / "tmpx"
    temp_copy.mkdir(parents=True)
    tags = tracking.dvc_context(temp_copy, env)
    assert tags == {"dvc.stage": "train@flap4", "dvc.exp.name": "my-exp", "dvc.exp.baseline_rev": "a" * 40,
                    "dvc.executor": "tempdir", "mlflow.source.git.commit": "a" * 40}
    assert tracking.dvc_context(tmp_path, {"DVC_STAGE": "train@flap4"})["dvc.executor"] == "none"
    assert tracking.run_name("train", "flap4", "seed0", exp="my-exp") == "train flap4 seed0 my-exp"
    assert tracking.run_name("train", "flap4", "seed0", exp="") == "train flap4 seed0"
    # The config hash ignores where outputs and runs go.
    other = _cfg(experiment="other")
    other.paths.metrics = "/somewhere/else"
    assert run_config_hash(other) == run_config_hash(_cfg())
    changed = _cfg()
    changed.seed = 4
    assert run_config_hash(changed) != run_config_hash(_cfg())


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True, text=True,
                          env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@example.invalid",
                               "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@example.invalid",
                               "PATH": "/usr/bin:/bin"}).stdout.strip()


def test_link_experiments_tags_runs_with_their_experiments_commit(tmp_path, monkeypatch):
    import mlflow

    root = tmp_path / "project"
    root.mkdir()
    _git(root, "init", "-q")
    _git(root, "commit", "-q", "--allow-empty", "-m", "baseline")
    baseline = _git(root, "rev-parse", "HEAD")
    _git(root, "commit", "-q", "--allow-empty", "-m", "experiment")
    exp_commit = _git(root, "rev-parse", "HEAD")
    _git(root, "update-ref", f"refs/exps/{baseline[:2]}/{baseline[2:]}/my-exp", exp_commit)

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setenv("DVC_ROOT", str(root))
    monkeypatch.setenv("DVC_EXP_NAME", "my-exp")
    monkeypatch.setenv("DVC_EXP_BASELINE_REV", baseline)
    with tracking.stage_run(run_context(_cfg()), "train", ("flap4", "seed3")) as run:
        pass
    client = mlflow.MlflowClient(uri)
    assert tracking.link_experiments(uri, root) == 1
    assert tracking.link_experiments(uri, root) == 0
    monkeypatch.setenv("DVC_EXP_NAME", "not-committed-yet")
    with tracking.stage_run(run_context(_cfg()), "train", ("flap4", "seed3")) as pending:
        pass
    assert client.get_run(run.info.run_id).data.tags["dvc.exp.rev"] == exp_commit
    assert client.get_run(run.info.run_id).info.run_name == "train flap4 seed3 my-exp"
    assert "dvc.exp.rev" not in client.get_run(pending.info.run_id).data.tags


def test_child_runs_hang_under_the_stage_run(tmp_path, monkeypatch):
    import mlflow

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setenv("DVC_ROOT", str(tmp_path))
    for var in ("DVC_EXP_NAME", "DVC_EXP_BASELINE_REV", "DVC_STAGE"):
        monkeypatch.delenv(var, raising=False)
    with tracking.stage_run(run_context(_cfg()), "controllers") as parent:
        for name in ("a", "b"):
            with tracking.stage_run(run_context(_cfg()), "controllers", (name,), parent_run_id=parent.info.run_id):
                mlflow.log_metric("x", 1.0)
    client = mlflow.MlflowClient(uri)
    runs = client.search_runs([parent.info.experiment_id])
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert sorted(r.info.run_name for r in children) == ["controllers a", "controllers b"]
    assert len(runs) == 3 and all(r.info.status == "FINISHED" for r in runs)


@pytest.mark.parametrize("key", ["sweep:/x/y", "sweep:/x/it's"])
def test_parent_run_is_found_again_by_its_key(tmp_path, key):
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    experiment = tracking.use_experiment(mlflow.get_tracking_uri(), "e", tmp_path / "a")
    first = tracking.parent_run(experiment, key, "sweep y")
    assert tracking.parent_run(experiment, key, "sweep y") == first
    assert tracking.parent_run(experiment, key + "z", "sweep z") != first


# ---- issue 23: a tracking server that does not answer ---------------------------------------------------------
def _silent_server():
    """A TCP port that accepts connections and never answers (a hung server, a firewall's black hole)."""
    import socket

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    return server, f"http://127.0.0.1:{server.getsockname()[1]}"


def test_an_unreachable_tracking_server_stops_the_stage_in_bounded_time_naming_the_uri(tmp_path, monkeypatch):
    """``MLFLOW_TRACKING_URI=http://127.0.0.1:9 python -m pipeline.control.train flap4`` printed nothing for 240 s;
    now the stage's MLflow run is refused at once (refused port) or after ``mlflow.server_timeout_s`` (a server
    that accepts and never answers), with one line naming the URI, before the stage's outputs are replaced."""
    import time

    from pipeline.io.atomic import write_json
    from pipeline.io.stage import Stage, error_lines, exit_status

    monkeypatch.setenv("DVC_ROOT", str(tmp_path))
    server, silent = _silent_server()
    try:
        for uri, bound_s in (("http://127.0.0.1:9", 1.0), (silent, 4.0)):
            monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
            (tmp_path / "metrics").mkdir(exist_ok=True)
            (tmp_path / "metrics" / "train_flap4.json").write_text('{"previous": true}\n')
            start = time.perf_counter()
            with pytest.raises(tracking.TrackingServerUnreachable) as error:
                with Stage("train@flap4", files=[tmp_path / "metrics" / "train_flap4.json"]) as stage, \
                        tracking.stage_run(run_context(_cfg(server_timeout_s=1.5)), "train", ("flap4",), root=tmp_path):
                    write_json(stage.out(tmp_path / "metrics" / "train_flap4.json"), {"new": True})
            elapsed = time.perf_counter() - start
            lines = error_lines("train@flap4", error.value)
            assert elapsed < bound_s and exit_status(error.value) == 3, (uri, elapsed)
            assert uri in lines[0] and lines[0].startswith("train@flap4: MLFLOW_TRACKING_URI: ") and len(lines) == 2
            assert "mlflow.on_unreachable=local" in lines[1]
            assert (tmp_path / "metrics" / "train_flap4.json").read_text() == '{"previous": true}\n'
            assert not (tmp_path / "mlflow.db").exists()
    finally:
        server.close()


def test_with_on_unreachable_local_the_stage_logs_to_the_local_store(tmp_path, monkeypatch):
    monkeypatch.setenv("DVC_ROOT", str(tmp_path))
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:9")
    with pytest.warns(UserWarning, match=r"http://127\.0\.0\.1:9.*sqlite:///mlflow\.db"):
        uri = tracking.reachable_tracking_uri(run_context(_cfg(on_unreachable="local")).mlflow, tmp_path)
    assert uri == f"sqlite:///{tmp_path / 'mlflow.db'}"
    with pytest.raises(Exception, match="on_unreachable"):
        tracking.reachable_tracking_uri(run_context(_cfg(on_unreachable="retry")).mlflow, tmp_path)
    monkeypatch.delenv("MLFLOW_TRACKING_URI")                     # a local store is never asked
    assert tracking.reachable_tracking_uri(run_context(_cfg(server_timeout_s=0.001)).mlflow, tmp_path) == uri


def test_buffered_metrics_reach_the_run_only_when_flushed_with_their_steps_and_times(tmp_path):
    """A training's curves are kept and written in batches (1000 per request, MLflow's limit): nothing before
    the flush, every point with its step and the time it was logged at after it."""
    import time

    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")    # the store the flush writes to
    client = mlflow.MlflowClient()
    run_id = client.create_run(client.create_experiment("e")).info.run_id
    before = int(time.time() * 1000)
    curves = tracking.BufferedMetrics(run_id)
    for step in range(1, 601):      # 1 200 points: two batches
        curves({"episode_reward": float(step), "checkpoint_wrbm_p2p": 2.0 * step}, step=10 * step)
    after = int(time.time() * 1000)
    assert len(curves) == 1200 and client.get_metric_history(run_id, "episode_reward") == []
    curves.flush()
    assert len(curves) == 0
    history = sorted(client.get_metric_history(run_id, "checkpoint_wrbm_p2p"), key=lambda m: m.step)
    assert [m.step for m in history] == [10 * s for s in range(1, 601)]
    assert [m.value for m in history] == [2.0 * s for s in range(1, 601)]
    assert all(before <= m.timestamp <= after for m in history)
    assert len(client.get_metric_history(run_id, "episode_reward")) == 600


def test_buffered_metrics_are_written_when_the_training_fails_and_the_failure_is_kept(tmp_path):
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")    # the store the flush writes to
    client = mlflow.MlflowClient()
    experiment = client.create_experiment("e")
    run_ids = [client.create_run(experiment).info.run_id for _ in range(2)]
    with pytest.raises(RuntimeError, match="diverged"):
        with tracking.buffered_metrics(run_ids) as (first, second):
            first({"episode_reward": 1.0}, step=5)
            second({"episode_reward": 2.0}, step=5)
            raise RuntimeError("diverged")
    assert [(m.step, m.value) for m in client.get_metric_history(run_ids[0], "episode_reward")] == [(5, 1.0)]
    assert [(m.step, m.value) for m in client.get_metric_history(run_ids[1], "episode_reward")] == [(5, 2.0)]
