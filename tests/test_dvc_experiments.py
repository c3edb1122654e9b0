"""DVC experiments and MLflow: runs of ``dvc exp run --temp`` and of the queue land in the project's store.

DVC executes such experiments in a temporary copy under ``.dvc/tmp/exps/`` and deletes it afterwards; the runs
must be in the project's own ``mlflow.db``, tagged with the experiment's name and, once DVC has committed it,
the experiment's commit. Tiny profile (``conf/profile/ci.yaml``), in a scratch copy of this checkout.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.tools.checkout_copy import project_copy

pytestmark = pytest.mark.slow


def _env() -> dict:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("DVC_", "MLFLOW_TRACKING_URI", "MLFLOW_RUN_ID")) and k != "PYTHONPATH"}
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"
    env["MLFLOW_DISABLE_TELEMETRY"] = "true"
    env["GIT_AUTHOR_NAME"] = env["GIT_COMMITTER_NAME"] = "test"
    env["GIT_AUTHOR_EMAIL"] = env["GIT_COMMITTER_EMAIL"] = "test@example.invalid"
    return env


def _run(args, cwd: Path, timeout: float = 900) -> str:
    done = subprocess.run(args, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{' '.join(map(str, args))}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def tiny_project(tmp_path_factory) -> Path:
    root = project_copy(tmp_path_factory.mktemp("dvcexp") / "project")
    dvc = [sys.executable, "-m", "dvc"]
    _run([sys.executable, "-m", "pipeline.config", "compose", "+profile=ci"], root)
    _run(["git", "add", "-A"], root)
    _run(["git", "commit", "-q", "-m", "tiny profile"], root)
    _run([*dvc, "repro", "assemble"], root)        # the models, cached, so the experiments only train
    _run(["git", "add", "-A"], root)
    _run(["git", "commit", "-q", "-m", "models"], root)
    return root


def _runs(root: Path) -> list:
    import mlflow

    client = mlflow.MlflowClient(f"sqlite:///{root / 'mlflow.db'}")
    ids = [e.experiment_id for e in client.search_experiments()]
    return client.search_runs(ids, filter_string="tags.stage = 'train'")


def test_temp_and_queued_experiments_land_in_the_projects_store(tiny_project):
    root = tiny_project
    dvc = [sys.executable, "-m", "dvc"]
    baseline = _run(["git", "rev-parse", "HEAD"], root).strip()

    _run([*dvc, "exp", "run", "--temp", "train@flap4", "-n", "exp-temp", "-S", "+profile=ci", "-S", "seed=1"], root)
    _run([*dvc, "exp", "run", "--queue", "train@flap4", "-n", "exp-queued", "-S", "+profile=ci", "-S", "seed=2"],
         root)
    try:
        _run([*dvc, "queue", "start"], root)
        deadline = time.monotonic() + 900
        while True:
            status = _run([*dvc, "queue", "status"], root)
            if "exp-queued" in status and not any(w in status for w in ("Queued", "Running")):
                break
            assert time.monotonic() < deadline, status
            time.sleep(5)
        assert "Success" in status, status + _run([*dvc, "queue", "logs", "exp-queued"], root)
    finally:
        subprocess.run([*dvc, "queue", "stop"], cwd=root, env=_env(), capture_output=True, timeout=120)

    assert not list((root / ".dvc" / "tmp").glob("exps/**/mlflow.db"))
    # the stage's run per experiment (the tiny profile trains several seeds: one child run per seed under it)
    runs = _runs(root)
    by_exp = {r.data.tags.get("dvc.exp.name"): r for r in runs if "mlflow.parentRunId" not in r.data.tags}
    assert {"exp-temp", "exp-queued"} <= set(by_exp), sorted(map(str, by_exp))
    for name, seed in (("exp-temp", "1"), ("exp-queued", "2")):
        tags = by_exp[name].data.tags
        assert by_exp[name].info.run_name == f"train flap4 {name}"
        children = sorted(r.info.run_name for r in runs
                          if r.data.tags.get("mlflow.parentRunId") == by_exp[name].info.run_id)
        assert children and children[0] == f"train flap4 seed{seed} {name}", children
        assert by_exp[name].info.status == "FINISHED"
        assert tags["dvc.executor"] == "tempdir"
        assert tags["dvc.stage"] == "train@flap4"
        assert tags["dvc.exp.baseline_rev"] == baseline
        assert tags["mlflow.source.git.commit"] == baseline
        assert tags["seed"] == seed and tags["actuator_set"] == "flap4" and len(tags["config_hash"]) == 12

    # DVC makes the experiment's commit after its last stage; `tracking link` records it on the runs (so does
    # the start of every later tracked run: the queued run's start already linked the --temp run).
    refs = dict(line.split() for line in _run(
        ["git", "for-each-ref", "refs/exps", "--format=%(refname) %(objectname)"], root).splitlines())
    out = _run([sys.executable, "-m", "pipeline.control.tracking", "link"], root)
    assert "runs tagged with their DVC experiment's commit" in out, out
    assert _run([sys.executable, "-m", "pipeline.control.tracking", "link"], root).startswith("0 runs tagged")
    by_exp = {r.data.tags.get("dvc.exp.name"): r for r in _runs(root)}
    for name in ("exp-temp", "exp-queued"):
        rev = by_exp[name].data.tags["dvc.exp.rev"]
        assert refs[f"refs/exps/{baseline[:2]}/{baseline[2:]}/{name}"] == rev
