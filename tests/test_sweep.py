"""A two-job Hydra multirun sweep (joblib launcher, tiny training) logs two tagged MLflow runs."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from pipeline.config import REPO_ROOT
from pipeline.io.ase_model import save_ase_model
from pipeline.model.toy import toy_ase_model

TINY = ["train=sac_paper", "gust.chirp.sweep_s=0.4", "gust.chirp.duration_s=0.5", "gust.chirp.f0_hz=5.0", "gust.chirp.f1_hz=12.0",
        "train.sac.episodes=4", "train.schedule.n_envs=4", "train.sac.learning_starts=200",
        "train.sac.batch_size=32", "train.checkpoints=1", "train.progress_every_s=1000",
        "train.sac.buffer_size=10000", "flow.envelope_airspeeds_ms=[30.0,40.0,50.0]"]


# 28 s of two Hydra/joblib processes (the slowest default test, 2026-12-21): in .ci/run's third job instead
@pytest.mark.slow
def test_two_job_sweep_gives_two_tagged_runs(tmp_path):
    import mlflow

    save_ase_model(toy_ase_model(), tmp_path / "models" / "ase_30ms.nc")
    store = f"sqlite:///{tmp_path / 'mlflow.db'}"
    sweep_dir = tmp_path / "multirun" / "tiny-sweep"
    command = [sys.executable, "-m", "pipeline.sweep", "-m", "hydra/launcher=joblib_local", "seed=0,1",
               "train.actuator_set=flap4", f"paths.models={tmp_path / 'models'}",
               f"train.mlflow_artifacts={tmp_path / 'artifacts'}", f"hydra.sweep.dir={sweep_dir}", *TINY]
    env = {**os.environ, "MLFLOW_TRACKING_URI": store, "MLFLOW_DISABLE_TELEMETRY": "true"}
    done = subprocess.run(command, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]

    mlflow.set_tracking_uri(store)
    runs = mlflow.search_runs(experiment_names=["gla-demonstrator"],
                              filter_string="tags.sweep = 'tiny-sweep' and tags.stage = 'train'", output_format="list")
    assert len(runs) == 2
    # One sweep parent, one seed group under it (the jobs differ only in their seed), the jobs under the group.
    parents = {r.data.tags["gla.run_kind"]: r for r in mlflow.search_runs(
        experiment_names=["gla-demonstrator"], filter_string="tags.sweep = 'tiny-sweep' and tags.stage = 'sweep'",
        output_format="list")}
    assert set(parents) == {"sweep", "seed_group"}
    sweep, group = parents["sweep"], parents["seed_group"]
    assert sweep.info.run_name == "sweep tiny-sweep" and sweep.info.status == "FINISHED"
    assert group.data.tags["mlflow.parentRunId"] == sweep.info.run_id
    assert {r.data.tags["mlflow.parentRunId"] for r in runs} == {group.info.run_id}
    values = sorted(r.data.metrics["wrbm_reduction_pct_8p6hz"] for r in runs)
    assert group.data.metrics["wrbm_reduction_pct_8p6hz_median"] == pytest.approx(sum(values) / 2)
    # The summary line at the end of the sweep (Hydra logs it to the console and multirun.log).
    assert "sweep tiny-sweep: 2 jobs, 2 finished; wrbm_reduction_pct_8p6hz median" in done.stdout + done.stderr
    by_job = {r.data.tags["sweep_job"]: r for r in runs}
    assert set(by_job) == {"0", "1"}
    for job, run in by_job.items():
        assert run.info.status == "FINISHED"
        assert run.info.run_name == f"train flap4 seed{job} tiny-sweep/{job}"
        assert run.data.params["seed"] == job                     # seed=0,1 in job order
        assert f"seed={job}" in run.data.tags["sweep_overrides"]
        assert run.data.tags["actuator_set"] == "flap4"
        assert run.data.tags["seed"] == job and run.data.tags["stage"] == "train"
        assert "wrbm_reduction_pct_8p6hz" in run.data.metrics
        assert (sweep_dir / job / "policies" / "flap4" / "actor_numpy.npz").exists()
        assert (sweep_dir / job / "metrics" / "train_flap4.json").exists()
    rewards = [r.data.metrics["episode_reward"] for r in runs]
    assert rewards[0] != pytest.approx(rewards[1], rel=1e-12)   # different seeds, different runs


def test_a_failed_job_is_one_line_naming_job_overrides_and_key(tmp_path, capsys):
    """The job records its error instead of raising it through the joblib pool; the end-of-sweep callback
    prints one line per failed job and exits with the error's status (3: configuration)."""
    from omegaconf import OmegaConf

    from pipeline.io.errors import ConfigError
    from pipeline.sweep import SweepSummary, job_errors, record_job_error

    for num, value in enumerate(("0", "-1")):
        (tmp_path / str(num)).mkdir()
        record_job_error(tmp_path / str(num), num, [f"flow.airspeed_ms={value}"],
                         ConfigError("flow.airspeed_ms", "airspeed_ms", "a number > 0", value))
    assert [r["status"] for r in job_errors(tmp_path)] == [3, 3]
    with pytest.raises(SystemExit) as stop:
        SweepSummary().on_multirun_end(OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}}))
    assert stop.value.code == 3
    lines = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("  hint:")]
    assert lines == ["sweep job 0 [flow.airspeed_ms=0]: flow.airspeed_ms: field 'airspeed_ms': expected a number "
                     "> 0, found 0",
                     "sweep job 1 [flow.airspeed_ms=-1]: flow.airspeed_ms: field 'airspeed_ms': expected a number "
                     "> 0, found -1"]


# ~20 s: two joblib workers start (torch import) and fail at once
@pytest.mark.slow
def test_a_sweep_with_a_bad_value_prints_one_line_per_job_and_no_pool_traceback(tmp_path):
    command = [sys.executable, "-m", "pipeline.sweep", "-m", "hydra/launcher=joblib_local", "flow.airspeed_ms=0,-1",
               f"train.mlflow_artifacts={tmp_path / 'artifacts'}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    env = {**os.environ, "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}",
           "MLFLOW_DISABLE_TELEMETRY": "true"}
    done = subprocess.run(command, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 3, done.stderr[-3000:]
    assert "Traceback" not in done.stderr and "BrokenProcessPool" not in done.stderr, done.stderr
    errors = [line for line in done.stderr.splitlines() if line and not line.startswith("  hint:")]
    assert len(errors) == 2 and all("flow.airspeed_ms" in e and e.startswith("sweep job ") for e in errors), errors
