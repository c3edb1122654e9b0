"""MLflow tracking of training runs: store selection, parameters, and SB3's logger routed to MLflow.

Store: ``MLFLOW_TRACKING_URI`` if set (e.g. a tracking server), otherwise ``cfg.mlflow.tracking_uri``
(default ``sqlite:///mlflow.db`` at the repository root). The experiment (one per study, ``cfg.mlflow.experiment``)
is created with an explicit artifact location, because the SQLite store has no default one of its own.

Runs are started with :func:`start_run`: tagged with the process that runs them (``gla.host``, ``gla.pid``,
``gla.process_start``) and ended ``KILLED`` when the stage is interrupted (SIGINT, SIGTERM). A run whose
process was SIGKILLed cannot end itself; :func:`use_experiment` marks such runs ``KILLED`` the next time a
stage uses the experiment, so no run stays ``RUNNING`` after its process is gone.
"""

from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path
from typing import Any, Iterator

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import mlflow  # noqa: E402  (telemetry switch must be set before the import)
from stable_baselines3.common.logger import KVWriter  # noqa: E402

from pipeline.io.stage import StageInterrupted, process_alive, process_identity  # noqa: E402

log = logging.getLogger(__name__)


class MLflowOutputFormat(KVWriter):
    """SB3 logger output that sends every numeric entry (losses, entropy coefficient, ...) to the active run."""

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        metrics = {}
        for key, value in key_values.items():
            excluded = key_excluded.get(key) or ()
            if "mlflow" in excluded or isinstance(value, (str, bool)) or not hasattr(value, "__float__"):
                continue
            metrics[key.replace("/", "_")] = float(value)
        if metrics:
            mlflow.log_metrics(metrics, step=int(step))

    def close(self) -> None:
        pass


def tracking_uri(cfg, repo_root: Path) -> str:
    """The store URI: environment override, else the configured one (relative SQLite paths from ``repo_root``)."""
    uri = os.environ.get("MLFLOW_TRACKING_URI") or str(cfg.mlflow.tracking_uri)
    prefix = "sqlite:///"
    if uri.startswith(prefix) and not uri[len(prefix):].startswith("/"):
        uri = prefix + str((repo_root / uri[len(prefix):]).resolve())
    return uri


def use_experiment(uri: str, experiment: str, artifact_location: Path) -> str:
    """Point MLflow at ``uri`` and make ``experiment`` active (creating it with ``artifact_location``)."""
    mlflow.set_tracking_uri(uri)
    existing = mlflow.get_experiment_by_name(experiment)
    if existing is None:
        experiment_id = mlflow.create_experiment(experiment, artifact_location=Path(artifact_location).resolve().as_uri())
    else:
        experiment_id = existing.experiment_id
    mlflow.set_experiment(experiment_id=experiment_id)
    close_orphaned_runs(experiment_id)
    return experiment_id


def process_tags() -> dict[str, str]:
    """The tags that let a later process see whether a run's process is still alive."""
    me = process_identity()
    return {"gla.host": str(me["host"]), "gla.pid": str(me["pid"]), "gla.process_start": str(me["started"])}


@contextlib.contextmanager
def start_run(run_name: str, tags: dict[str, str] | None = None) -> Iterator[Any]:
    """``mlflow.start_run`` with :func:`process_tags`; ends the run ``KILLED`` on SIGINT/SIGTERM (MLflow itself
    ends it ``FAILED`` on an error and ``FINISHED`` otherwise)."""
    with mlflow.start_run(run_name=run_name, tags={**process_tags(), **(tags or {})}) as run:
        try:
            yield run
        except (KeyboardInterrupt, StageInterrupted):
            mlflow.end_run(status="KILLED")
            raise


def close_orphaned_runs(experiment_id: str) -> list[str]:
    """Mark ``KILLED`` every ``RUNNING`` run of the experiment whose process (:func:`process_tags`) is gone;
    returns their ids. Runs without those tags (started before they existed) are left alone."""
    client = mlflow.MlflowClient()
    closed = []
    for run in client.search_runs([experiment_id], filter_string="attributes.status = 'RUNNING'"):
        tags = run.data.tags
        if "gla.pid" not in tags:
            continue
        owner = {"host": tags.get("gla.host"), "pid": tags.get("gla.pid"),
                 "started": None if tags.get("gla.process_start") in (None, "None") else tags["gla.process_start"]}
        if owner["pid"] == str(os.getpid()) or process_alive(owner):
            continue
        client.set_terminated(run.info.run_id, status="KILLED")
        closed.append(run.info.run_id)
        log.warning("MLflow run %s (%s) was left RUNNING by a killed process %s; marked KILLED",
                    run.info.run_id, run.info.run_name, owner["pid"])
    return closed


def flatten(config: dict, prefix: str = "") -> Iterator[tuple[str, str]]:
    """``("train.sac.gamma", "0.9999")`` pairs of a nested config dict."""
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from flatten(value, name + ".")
        else:
            yield name, str(value)


def log_config(config: dict) -> None:
    """Log all resolved parameters of the run (in batches; MLflow caps one request at 100 parameters)."""
    items = list(flatten(config))
    for start in range(0, len(items), 100):
        mlflow.log_params(dict(items[start:start + 100]))
