"""SIGKILL mid-stage (issue 12, issue 14 item 10): the real ``assemble`` and ``train`` stages, tiny profile
(conf/profile/ci.yaml), killed in a subprocess while they compute or write, leave either the previous complete
outputs or none; the next run leaves no temporary file; a killed training's MLflow run does not stay RUNNING."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pipeline.config import compose_config, run_context
from pipeline.io.stage import STAGING

REPO = Path(__file__).resolve().parents[1]


def snapshot(paths: list[Path]) -> dict[str, str]:
    """Relative file -> sha256 for every file of ``paths`` (files or folders), staging folders excluded."""
    out = {}
    for path in paths:
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else []
        for f in files:
            out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def kill_when(command: list[str], ready, cwd: Path, env: dict, timeout_s: float = 120.0) -> bool:
    """Start ``command``, SIGKILL it as soon as ``ready()`` is true; returns whether it was killed (False: it
    ended by itself first)."""
    process = subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            if process.poll() is not None:
                return False
            if ready():
                process.send_signal(signal.SIGKILL)
                process.wait(timeout=30)
                return True
            time.sleep(0.005)
        raise AssertionError(f"{command} never reached the kill point")
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def staged(root: Path, stage: str, pattern: str) -> bool:
    return any(root.glob(f"**/{STAGING}/{stage}.*/{pattern}"))


def _env(tmp_path: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}",
           "MLFLOW_DISABLE_TELEMETRY": "true"}
    env.pop("GLA_DEBUG", None)
    return env


# ---- assemble --------------------------------------------------------------------------------------------------
def _assemble_in_child(params: str) -> None:
    """The stage's body in a forked child (the modules are already imported: no start-up cost)."""
    from pipeline.config import load_params
    from pipeline.model import assemble

    try:
        assemble.run(load_params(params))
    finally:
        os._exit(0)


def kill_forked_when(target, args: tuple, ready, timeout_s: float = 120.0) -> bool:
    """:func:`kill_when` for a forked child running ``target(*args)``."""
    import multiprocessing

    process = multiprocessing.get_context("fork").Process(target=target, args=args)
    process.start()
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            if not process.is_alive():
                return False
            if ready():
                os.kill(process.pid, signal.SIGKILL)
                process.join(30)
                return True
            time.sleep(0.002)
        raise AssertionError("the stage never reached the kill point")
    finally:
        if process.is_alive():
            process.kill()
            process.join()


def assemble_outputs(root: Path) -> list[Path]:
    return [root / "models", root / "plots" / "model", root / "metrics" / "model.json",
            root / "metrics" / "summaries" / "model.json", root / "metrics" / "timings" / "assemble.json"]


def test_sigkill_of_assemble_leaves_the_old_outputs_or_none(tmp_path):
    """Tiny profile; killed once over a previous generation, once on a first run, each time after it has
    written its first model file; the next run of the stage leaves no staging folder or temporary file."""
    from pipeline.io.atomic import write_json
    from pipeline.io.stage import Stage
    from pipeline.model.demonstrator import build_raw_matrices

    root = tmp_path
    cfg = compose_config(["+profile=ci", f"paths.demonstrator_matrices={root}/raw/matrices.mat",
                          f"paths.models={root}/models", f"paths.plots={root}/plots", f"paths.metrics={root}/metrics"])
    build_raw_matrices(cfg)
    (root / "params.yaml").write_text(OmegaConf.to_yaml(cfg))
    outputs = assemble_outputs(root)
    for path in outputs:   # a previous complete generation (its contents do not matter here)
        target = path / "previous.nc" if path.suffix != ".json" else path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(f"previous {path.name}")
    ready = lambda: staged(root, "assemble", "models/ase_*ms.nc")   # noqa: E731
    for previous in (True, False):
        before = snapshot(outputs)
        assert bool(before) == previous
        assert kill_forked_when(_assemble_in_child, (str(root / "params.yaml"),), ready), "finished before the kill"
        assert snapshot(outputs) == before             # the old generation, byte for byte, or nothing at all
        assert list(root.rglob(STAGING))                # what the killed run left ...
        for path in outputs:
            shutil.rmtree(path) if path.is_dir() else path.unlink(missing_ok=True)

    # ... the next run of the stage removes before it starts (its own work is beside the point here: a
    # complete assemble run costs seconds of figure drawing, the recovery is what is tested)
    with Stage("assemble", dirs=[root / "models", root / "plots" / "model"],
               files=[root / "metrics" / "model.json", root / "metrics" / "summaries" / "model.json"],
               timings_dir=root / "metrics" / "timings") as stage:
        left = {p.name for p in root.rglob(f"{STAGING}/assemble.*")}   # the killed runs' folders are gone
        assert left == {f"assemble.{os.getpid()}"}
        write_json(stage.out(root / "metrics" / "model.json"), {})
        write_json(stage.out(root / "metrics" / "summaries" / "model.json"), {})
    assert not list(root.rglob(STAGING)) and not list(root.rglob(".*"))   # no staging, no temporary file


# ---- train -----------------------------------------------------------------------------------------------------
TINY = ["train=sac_paper", "+profile=ci", "gust.chirp.sweep_s=0.4", "gust.chirp.duration_s=0.5", "gust.chirp.f0_hz=5.0",
        "gust.chirp.f1_hz=12.0", "train.sac.episodes=8", "train.schedule.n_envs=4", "train.sac.learning_starts=200",
        "train.sac.batch_size=32", "train.checkpoints=2", "train.progress_every_s=1000", "flow.envelope_airspeeds_ms=[30.0,40.0,50.0]"]
TRAIN = ("import sys; from pipeline.config import load_params; from pipeline.control.train import run_stage; "
         "from pipeline.io.ase_model import load_ase_model; cfg = load_params(sys.argv[1]); "
         "run_stage(cfg, 'flap4', [load_ase_model(sys.argv[2])], params_file=None)")


def train_outputs(root: Path) -> list[Path]:
    return [root / "policies" / "flap4", root / "plots" / "train" / "flap4", root / "metrics" / "train_flap4.json",
            root / "metrics" / "timings" / "train_flap4.json"]


def mlflow_runs(root: Path, experiment: str):
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{root / 'mlflow.db'}")
    return mlflow.search_runs(experiment_names=[experiment], output_format="list")


@pytest.mark.slow   # three tiny trainings and two fresh interpreters (torch, SB3, MLflow): ~1 min
def test_sigkill_of_train_leaves_the_old_policy_and_no_running_mlflow_run(tmp_path, monkeypatch):
    from pipeline.control import tracking
    from pipeline.control.train import run_stage
    from pipeline.io.ase_model import save_ase_model
    from pipeline.model.toy import toy_ase_model

    root = tmp_path
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{root / 'mlflow.db'}")
    model_file = root / "models" / "ase_30ms.nc"
    save_ase_model(toy_ase_model(), model_file)
    cfg = compose_config(TINY + [f"paths.policies={root}/policies", f"paths.metrics={root}/metrics",
                                 f"paths.plots={root}/plots", f"paths.models={root}/models",
                                 f"train.mlflow_artifacts={root}/artifacts"])
    (root / "params.yaml").write_text(OmegaConf.to_yaml(cfg))
    run_stage(cfg, "flap4", [toy_ase_model()], params_file=None)        # the previous, complete generation
    outputs = train_outputs(root)
    before = snapshot(outputs)
    assert {str(root / "policies" / "flap4" / "actor_numpy.npz"), str(root / "metrics" / "train_flap4.json"),
            str(root / "metrics" / "timings" / "train_flap4.json")} <= set(before)
    command = [sys.executable, "-c", TRAIN, str(root / "params.yaml"), str(model_file)]

    # killed while training: its staging folder exists, nothing is in place yet
    assert kill_when(command, lambda: staged(root, "train@flap4", "flap4"), root, _env(root))
    assert snapshot(outputs) == before
    runs = {r.info.run_id: r.info.status for r in mlflow_runs(root, str(cfg.mlflow.experiment))}
    assert sorted(runs.values()) in (["FINISHED"], ["FINISHED", "RUNNING"])   # killed before or after start_run

    # killed late, while writing the exported policy: still the old generation (or, had the kill come after the
    # commit, the complete new one)
    killed = kill_when(command, lambda: staged(root, "train@flap4", "flap4/actor_numpy.npz"), root, _env(root))
    now = snapshot(outputs)
    assert now == before or (not killed and set(now) == set(before)), "a mixed generation"
    statuses = [r.info.status for r in mlflow_runs(root, str(cfg.mlflow.experiment))]
    assert "RUNNING" in statuses

    # the next stage that uses the experiment marks the killed runs KILLED; the next run cleans the staging
    tracking.use_experiment(tracking.tracking_uri(run_context(cfg).mlflow, REPO), str(cfg.mlflow.experiment), root / "artifacts")
    statuses = [r.info.status for r in mlflow_runs(root, str(cfg.mlflow.experiment))]
    assert "RUNNING" not in statuses and statuses.count("KILLED") >= 1
    run_stage(cfg, "flap4", [toy_ase_model()], params_file=None)
    assert not list(root.rglob(STAGING))
    timings = str(root / "metrics" / "timings" / "train_flap4.json")
    assert {k: v for k, v in snapshot(outputs).items() if k != timings} == \
        {k: v for k, v in before.items() if k != timings}              # same config and seed: the same bytes


def test_a_run_left_running_by_a_killed_process_is_marked_killed(tmp_path, monkeypatch):
    """The MLflow half of the train test above, without training: a run interrupted by SIGINT ends KILLED; a
    RUNNING run whose process is gone (a pid that has exited) becomes KILLED when a stage next uses the
    experiment; a live one and one without process tags are left alone."""
    import mlflow

    from pipeline.control import tracking

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    cfg = compose_config([f"train.mlflow_artifacts={tmp_path / 'artifacts'}", "mlflow.experiment=orphans"])
    with pytest.raises(KeyboardInterrupt):
        with tracking.stage_run(run_context(cfg), "train", ("interrupted",)) as run:
            interrupted = run.info.run_id
            raise KeyboardInterrupt
    experiment = tracking.use_experiment(uri, "orphans", tmp_path / "artifacts")
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    client = mlflow.MlflowClient()
    dead = client.create_run(experiment, tags={**tracking.process_tags(), "gla.pid": gone.stdout.strip(),
                                               "gla.process_start": "None"}).info.run_id
    live = client.create_run(experiment, tags=tracking.process_tags()).info.run_id
    untagged = client.create_run(experiment).info.run_id
    assert tracking.close_orphaned_runs(experiment) == [dead]
    status = {run_id: client.get_run(run_id).info.status for run_id in (dead, live, untagged, interrupted)}
    assert status == {dead: "KILLED", live: "RUNNING", untagged: "RUNNING", interrupted: "KILLED"}
