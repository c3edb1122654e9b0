"""Hydra multirun sweeps over the training: one SAC policy per job, each job one MLflow run tagged with its sweep.

Local, two jobs at a time with the joblib launcher (one torch and BLAS thread per job)::

    python -m pipeline.sweep -m hydra/launcher=joblib_local \\
        train.reward.w_acceleration=0.05,0.1,0.2 seed=0,1

On a Slurm cluster with the submitit launcher (one CPU per job; edit ``conf/hydra/launcher/slurm.yaml``)::

    python -m pipeline.sweep -m hydra/launcher=slurm train.actuator_set=flap4,flaps34,flaps234,flaps1234

Any parameter of ``conf/`` can be swept (reward weights, seeds, ``train.actuator_set``,
``train.robust.randomise_airspeed=true,false``, config groups such as ``train=sac_paper,sac_fast``). Each job
trains ``train.actuator_set`` with the training stage's own code (:func:`pipeline.control.train.run_stage`)
and writes its policy, metrics and figures into its Hydra job folder
(``multirun/<date>/<time>/<job number>/``), never into the DVC stage outputs. The ASE models are read from
``paths.models``, so ``dvc repro assemble`` must have run.

MLflow: each job is one run in ``mlflow.experiment`` of the project's store (``MLFLOW_TRACKING_URI`` when set),
named ``<sweep id>/<job number>`` and tagged ``sweep`` (the sweep id: the name of the sweep folder, or
``hydra.sweep.dir=multirun/<your name>``), ``sweep_job``, ``sweep_overrides`` and ``actuator_set``. Filter a
sweep in the MLflow UI with ``tags.sweep = "<sweep id>"``.
"""

from __future__ import annotations

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from pipeline import settings
from pipeline.config import REPO_ROOT, config_hash
from pipeline.io import metric_keys

settings.register()   # conf/config.yaml composes onto the typed schema; @hydra.main below needs it registered


def job_config(cfg: DictConfig, job_dir: Path) -> DictConfig:
    """The composed job config, resolved and validated (:mod:`pipeline.settings`), with the policy/metrics/plot
    outputs moved into the job folder."""
    settings.validate(cfg, "sweep job")
    job_cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    job_cfg.paths.policies = str(job_dir / "policies")
    job_cfg.paths.metrics = str(job_dir / "metrics")
    job_cfg.paths.plots = str(job_dir / "plots")
    return job_cfg


def sweep_tags(sweep_dir: str, job_num: int, overrides: list[str], actuator_set: str) -> dict[str, str]:
    return {"sweep": Path(sweep_dir).name, "sweep_dir": str(sweep_dir), "sweep_job": str(job_num),
            "sweep_overrides": " ".join(overrides) or "(none)", "actuator_set": actuator_set}


def use_experiment_shared(uri: str, experiment: str, artifact_location: Path, lock_file: Path) -> str:
    """:func:`pipeline.control.tracking.use_experiment` for parallel jobs: the first job to get the lock creates
    the store's tables and the experiment, the others then find them (without the lock, two jobs starting on
    a fresh SQLite store both try to create its schema and one fails)."""
    import fcntl

    from pipeline.control import tracking

    lock_file.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_file, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            return tracking.use_experiment(uri, experiment, artifact_location)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def run_job(cfg: DictConfig, job_dir: Path, tags: dict[str, str]) -> dict:
    """Train one policy as a tagged MLflow run; returns the training metrics."""
    import mlflow

    from pipeline.control import tracking
    from pipeline.control.train import load_training_models, run_stage
    from pipeline.io.atomic import write_text

    job_cfg = job_config(cfg, job_dir)
    actuator_set = str(job_cfg.train.actuator_set)
    params_file = job_dir / "params.yaml"
    write_text(params_file, OmegaConf.to_yaml(job_cfg))
    models = load_training_models(job_cfg)

    # The run is created here, with the sweep tags, and handed to run_stage through MLFLOW_RUN_ID, which
    # mlflow.start_run resumes: the tags are in the store from the start, even if the training fails.
    uri = tracking.tracking_uri(job_cfg, REPO_ROOT)
    experiment_id = use_experiment_shared(uri, str(job_cfg.mlflow.experiment),
                                          REPO_ROOT / str(job_cfg.train.mlflow_artifacts),
                                          Path(tags["sweep_dir"]) / ".mlflow_store.lock")
    client = mlflow.MlflowClient(uri)
    run_name = f"{tags['sweep']}/{tags['sweep_job']}"
    run = client.create_run(experiment_id, run_name=run_name,
                            tags={**tags, "config_hash": config_hash(job_cfg)})
    os.environ["MLFLOW_RUN_ID"] = run.info.run_id
    try:
        metrics = run_stage(job_cfg, actuator_set, models, params_file=params_file)
    except BaseException:
        client.set_terminated(run.info.run_id, status="FAILED")
        raise
    finally:
        os.environ.pop("MLFLOW_RUN_ID", None)
    client.update_run(run.info.run_id, name=run_name)   # run_stage names runs by actuator set
    return metrics


@hydra.main(config_path="../conf", config_name="config", version_base=None)
def main(cfg: DictConfig) -> float | None:
    import threadpoolctl
    import torch

    from hydra.core.hydra_config import HydraConfig

    # One thread per job: parallel jobs share the cores, and more threads per small network only slow it down.
    torch.set_num_threads(1)
    threadpoolctl.threadpool_limits(1)
    hc = HydraConfig.get()
    job_dir = Path(hc.runtime.output_dir)
    sweep_dir = hc.sweep.dir if hc.mode.name == "MULTIRUN" else str(job_dir)
    job_num = hc.job.num if hc.mode.name == "MULTIRUN" else 0
    tags = sweep_tags(sweep_dir, job_num, list(hc.overrides.task), str(cfg.train.actuator_set))
    metrics = run_job(cfg, job_dir, tags)
    key = metric_keys.wrbm_reduction(metrics["reference_frequency_hz"])
    # The returned value is what optimising sweepers (e.g. Optuna) would maximise.
    return float(metrics[key]) if key in metrics else None


if __name__ == "__main__":
    main()
