"""Hydra multirun sweeps over the training: one SAC policy per job, each job one MLflow run tagged with its sweep.

Local, two jobs at a time with the joblib launcher (one torch, BLAS and numba thread per job)::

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
named ``train <set> seed<seed> <sweep id>/<job number>`` and tagged like a stage run
(:mod:`pipeline.control.tracking`) plus ``sweep`` (the sweep id: the name of the sweep folder, or
``hydra.sweep.dir=multirun/<your name>``), ``sweep_job``, ``sweep_overrides``. The job runs are children of one
parent run per sweep (``sweep <id>``); when the sweep varies ``seed``, the jobs that differ only in their seed
have a seed-group parent in between (``seeds <other overrides> <id>``). At the end of the sweep the
:class:`SweepSummary` callback logs one line per job and a summary line and closes the parent runs with the
median/mean/std over their children of the reference-frequency WRBM reduction. Filter a sweep in the MLflow UI
with ``tags.sweep = "<sweep id>"``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import hydra
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from pipeline import settings
from pipeline.config import REPO_ROOT, config_for_actuator_set, config_hash, run_context
from pipeline.settings.root import MlflowConfig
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


def _is_seed_override(override: str) -> bool:
    return override.lstrip("+~").split("=", 1)[0] == "seed"


def seed_group(overrides: list[str]) -> str | None:
    """The overrides of a job less its seed (``None`` if the job sets no seed): jobs with the same value are
    one seed group, i.e. the same settings trained with different seeds."""
    if not any(_is_seed_override(o) for o in overrides):
        return None
    return " ".join(o for o in overrides if not _is_seed_override(o)) or "(defaults)"


def sweep_key(sweep_dir: str | Path) -> str:
    return f"sweep:{Path(sweep_dir).resolve()}"


def parent_runs(experiment_id: str, tags: dict[str, str], overrides: list[str]) -> str:
    """Find or create the sweep's parent run (``sweep <id>``) and, if the sweep varies the seed, the job's seed
    group run under it (``seeds <overrides> <id>``); returns the id of the job's immediate parent."""
    from pipeline.control import tracking

    sweep_id = tracking.parent_run(experiment_id, sweep_key(tags["sweep_dir"]), f"sweep {tags['sweep']}",
                                   {"stage": "sweep", "sweep": tags["sweep"], "sweep_dir": tags["sweep_dir"],
                                    "gla.run_kind": "sweep"})
    group = seed_group(overrides)
    if group is None:
        return sweep_id
    return tracking.parent_run(experiment_id, f"{sweep_key(tags['sweep_dir'])}|{group}",
                               f"seeds {group} {tags['sweep']}",
                               {"stage": "sweep", "sweep": tags["sweep"], "seed_group": group,
                                "gla.run_kind": "seed_group"}, parent_run_id=sweep_id)


def run_job(cfg: DictConfig, job_dir: Path, tags: dict[str, str], overrides: list[str] | None = None) -> dict:
    """Train one policy as a tagged MLflow run under the sweep's parent runs; returns the training metrics."""
    import mlflow

    from pipeline.control import tracking
    from pipeline.control.train import load_training_models, run_stage
    from pipeline.io.atomic import write_text

    job_cfg = job_config(cfg, job_dir)
    actuator_set = str(job_cfg.train.actuator_set)
    job_cfg = config_for_actuator_set(job_cfg, actuator_set)      # the set's recipe (train.by_set)
    params_file = job_dir / "params.yaml"
    write_text(params_file, OmegaConf.to_yaml(job_cfg))
    models = load_training_models(job_cfg)

    # The run is created here, with the sweep tags, and handed to run_stage through MLFLOW_RUN_ID, which
    # mlflow.start_run resumes: the tags are in the store from the start, even if the training fails.
    root = tracking.project_root()
    context = run_context(job_cfg)
    uri = tracking.reachable_tracking_uri(context.mlflow, root)
    experiment_id = tracking.use_experiment(uri, str(context.mlflow.experiment),
                                            tracking.artifact_root(context.artifacts_dir, root))
    parent_id = parent_runs(experiment_id, tags, list(overrides or []))
    client = mlflow.MlflowClient(uri)
    name = tracking.run_name("train", actuator_set, f"seed{int(job_cfg.seed)}", f"{tags['sweep']}/{tags['sweep_job']}")
    run = client.create_run(experiment_id, run_name=name,
                            tags={**tracking.run_tags(context, "train", actuator_set, tags),
                                  "mlflow.parentRunId": parent_id})
    os.environ["MLFLOW_RUN_ID"] = run.info.run_id
    try:
        metrics = run_stage(job_cfg, actuator_set, models, params_file=params_file)
    except BaseException:
        client.set_terminated(run.info.run_id, status="FAILED")
        raise
    finally:
        os.environ.pop("MLFLOW_RUN_ID", None)
    return metrics


def reference_key(cfg) -> str:
    """The metric a sweep is summarised (and an optimising sweeper would maximise) by: the WRBM reduction at the
    run's reference frequency (first bending of the design model unless ``gust.reference_frequency_hz``)."""
    from pipeline.io.ase_model import load_ase_model, model_path
    from pipeline.model.responses import reference_frequency

    model = load_ase_model(model_path(REPO_ROOT / str(cfg.paths.models), float(cfg.flow.airspeed_ms)))
    return metric_keys.wrbm_reduction(reference_frequency(model, cfg.gust.reference_frequency_hz,
                                                          cfg.gust.reference_frequency_resolution_hz))


def sweep_summary(sweep_dir: Path, key: str) -> tuple[list[dict], str]:
    """Per-job results (from each job folder's ``metrics/train_*.json``) and one summary line."""
    import json
    import statistics

    jobs = []
    for job_dir in sorted((d for d in Path(sweep_dir).iterdir() if d.is_dir() and d.name.isdigit()),
                          key=lambda d: int(d.name)):
        files = sorted((job_dir / "metrics").glob("train_*.json"))
        metrics = json.loads(files[0].read_text()) if files else {}
        timings = job_dir / "metrics" / "timings" / files[0].name if files else None   # wall times: not metrics
        timing = json.loads(timings.read_text()) if timings is not None and timings.exists() else {}
        jobs.append({"job": int(job_dir.name), "finished": bool(files), "value": metrics.get(key),
                     "train_wall_s": timing.get("train_wall_s")})
    values = [(j["value"], j["job"]) for j in jobs if isinstance(j["value"], (int, float))]
    line = f"sweep {Path(sweep_dir).name}: {len(jobs)} jobs, {sum(j['finished'] for j in jobs)} finished"
    if values:
        best, best_job = max(values)
        line += (f"; {key} median {statistics.median(v for v, _ in values):.2f}, best {best:.2f} (job {best_job}),"
                 f" worst {min(values)[0]:.2f}")
    return jobs, line


JOB_ERROR_FILE = "job_error.json"
"""Written into a job folder by a failed job: ``{"lines": [...], "status": <exit status>}``."""


def record_job_error(job_dir: Path, job_num: int, overrides: list[str], error: BaseException) -> list[str]:
    """Write the one-line message of a failed job (the stage runner's :func:`~pipeline.io.stage.error_lines`,
    prefixed ``sweep job <n> [<overrides>]``) and its exit status to ``<job_dir>/job_error.json``; the lines.

    A job does not raise: an exception that crosses Hydra's joblib pool comes back as a traceback (or, if it
    cannot be pickled, as ``BrokenProcessPool``); :class:`SweepSummary` prints these lines instead."""
    from pipeline.io.atomic import write_json
    from pipeline.io.stage import error_lines, exit_status

    lines = error_lines(f"sweep job {job_num} [{' '.join(overrides) or 'no overrides'}]", error)
    write_json(Path(job_dir) / JOB_ERROR_FILE, {"lines": lines, "status": exit_status(error)})
    return lines


def job_errors(sweep_dir: Path) -> list[dict]:
    """The ``job_error.json`` records of a sweep's jobs, by job number."""
    import json

    files = sorted(Path(sweep_dir).glob(f"*/{JOB_ERROR_FILE}"), key=lambda f: int(f.parent.name)
                   if f.parent.name.isdigit() else -1)
    return [json.loads(f.read_text()) for f in files]


class SweepSummary(Callback):
    """Hydra callback (``conf/config.yaml``: ``hydra.callbacks``): at the end of a multirun, log one line per job
    and a summary line, and close the sweep's MLflow parent runs with the summary statistics."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        """Print the one-line error of every failed job (and exit with the first one's status after the summary
        of the others), then summarise the finished jobs."""
        import logging

        log = logging.getLogger("pipeline.sweep")
        sweep_dir = Path(str(config.hydra.sweep.dir))
        if not sweep_dir.is_dir():
            return
        failed = job_errors(sweep_dir)
        for record in failed:
            for line in record["lines"]:
                print(line, file=sys.stderr, flush=True)
        if failed and not any((d / "metrics").is_dir() for d in sweep_dir.iterdir() if d.is_dir()):
            raise SystemExit(failed[0]["status"])      # no job finished: nothing to summarise
        if not failed:
            self._summarise(config, sweep_dir, log)
            return
        try:
            self._summarise(config, sweep_dir, log)
        except Exception as error:   # noqa: BLE001 -- the jobs' errors above are the news; one line for this one
            print(f"sweep summary: {' '.join(str(error).split())}", file=sys.stderr, flush=True)
        raise SystemExit(failed[0]["status"])

    def _summarise(self, config: DictConfig, sweep_dir: Path, log) -> None:
        import statistics

        import mlflow

        from pipeline.control import tracking

        key = reference_key(config)
        jobs, line = sweep_summary(sweep_dir, key)
        for j in jobs:
            log.info("job %d: %s %s", j["job"], key, "failed" if not j["finished"] else j["value"])
        log.info(line)
        uri = tracking.tracking_uri(settings.group(config.mlflow, MlflowConfig, "mlflow"), tracking.project_root())
        client = mlflow.MlflowClient(uri)
        experiment = client.get_experiment_by_name(str(config.mlflow.experiment))
        if experiment is None:
            return
        pattern = tracking.quote(sweep_key(sweep_dir) + "%")
        for parent in client.search_runs([experiment.experiment_id],
                                          filter_string=f"tags.`{tracking.PARENT_KEY_TAG}` LIKE {pattern}"):
            children = client.search_runs([experiment.experiment_id],
                                          filter_string=f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'")
            values = [c.data.metrics[key] for c in children if key in c.data.metrics]
            if values:
                client.log_metric(parent.info.run_id, f"{key}_median", statistics.median(values))
                client.log_metric(parent.info.run_id, f"{key}_mean", statistics.fmean(values))
                if len(values) > 1:
                    client.log_metric(parent.info.run_id, f"{key}_std", statistics.stdev(values))
            client.set_tag(parent.info.run_id, "sweep_summary", line)
            client.set_terminated(parent.info.run_id, status="FINISHED")


@hydra.main(config_path="../conf", config_name="config", version_base=None)
def main(cfg: DictConfig) -> float | None:
    import numba
    import threadpoolctl
    import torch

    from hydra.core.hydra_config import HydraConfig

    # One thread per job: parallel jobs share the cores, and more threads per small network only slow it down
    # (numba's too: the fast learner's updates and the compiled simulations run their agents and runs in threads).
    torch.set_num_threads(1)
    threadpoolctl.threadpool_limits(1)
    numba.set_num_threads(1)
    hc = HydraConfig.get()
    job_dir = Path(hc.runtime.output_dir)
    sweep_dir = hc.sweep.dir if hc.mode.name == "MULTIRUN" else str(job_dir)
    job_num = hc.job.num if hc.mode.name == "MULTIRUN" else 0
    overrides = list(hc.overrides.task)
    tags = sweep_tags(sweep_dir, job_num, overrides, str(cfg.train.actuator_set))
    try:
        metrics = run_job(cfg, job_dir, tags, overrides)
    except Exception as error:   # noqa: BLE001 -- every job error becomes one line (GLA_DEBUG=1: traceback)
        if os.environ.get("GLA_DEBUG", "") not in ("", "0") or hc.mode.name != "MULTIRUN":
            raise
        record_job_error(job_dir, job_num, overrides, error)
        return None
    key = metric_keys.wrbm_reduction(metrics["reference_frequency_hz"])
    # The returned value is what optimising sweepers (e.g. Optuna) would maximise.
    return float(metrics[key]) if key in metrics else None


if __name__ == "__main__":
    main()
