"""MLflow tracking for every stage: one store per project, and runs that say what made them.

**Store.** ``MLFLOW_TRACKING_URI`` when set (e.g. a tracking server), otherwise ``mlflow.tracking_uri``
(default ``sqlite:///mlflow.db``), a relative SQLite path being taken from the *project root*
(:func:`project_root`), not from the folder the stage runs in: ``dvc exp run --temp`` and the experiment queue
execute the stages in a temporary copy under ``.dvc/tmp/exps/``, which DVC deletes afterwards. The local
artifact folder (``train.mlflow_artifacts``, relative to the project root as well) is given to experiments
created in a local store; a tracking server's experiments get the server's own artifact location.

**A server that does not answer.** A tracking server (``http(s)://``) is asked for ``/health`` first, with
``mlflow.server_timeout_s`` (default 30 s) to answer; without an answer the stage stops with one line naming the
URI (:class:`TrackingServerUnreachable`, exit status 3) before it writes anything, or -- with
``mlflow.on_unreachable: local`` -- goes on with the project's local store ``sqlite:///mlflow.db`` and a warning.
MLflow's own requests get the same timeout and two retries (``MLFLOW_HTTP_REQUEST_TIMEOUT``,
``MLFLOW_HTTP_REQUEST_MAX_RETRIES``, unless set), so a server that goes away later cannot hang a stage for long.

**Runs.** :func:`stage_run` opens one run per stage execution (or per controller, under a parent run), named
after what it is (``train flap4 seed0 <dvc experiment>``) and tagged with

==========================  =======================================================================
``stage``                   the pipeline stage (``train``, ``baselines``, ``controllers``, ``sweep``)
``dvc.stage``               DVC's stage address (``train@flap4``), when run by DVC
``dvc.exp.name``            the DVC experiment (``DVC_EXP_NAME``), when run by ``dvc exp run``
``dvc.exp.baseline_rev``    the commit the experiment was started from (``DVC_EXP_BASELINE_REV``)
``dvc.exp.rev``             the experiment's own commit, filled in by :func:`link_experiments` once
                            DVC has made it (it does so after the last stage finished)
``dvc.executor``            ``workspace``, ``tempdir`` (``--temp`` and the queue) or ``none``
``mlflow.source.git.commit`` the commit whose code ran (the baseline inside an experiment)
``config_hash``             :func:`pipeline.config.run_config_hash` of the composed configuration
``actuator_set``, ``seed``  where they apply
==========================  =======================================================================

Find an experiment's runs in the UI with ``tags.`dvc.exp.name` = 'my-exp'``; the runs of a plain
``dvc repro`` have ``dvc.exp.name`` unset.

**Killed stages.** Every run is also tagged with its process (``gla.host``, ``gla.pid``, ``gla.process_start``)
and ended ``KILLED`` when the stage is interrupted (SIGINT, SIGTERM; MLflow ends it ``FAILED`` on an error). A
SIGKILLed process cannot end its run: :func:`use_experiment` marks every ``RUNNING`` run whose process is gone
``KILLED`` the next time a stage uses the experiment (:func:`close_orphaned_runs`), so no run of a killed stage
stays ``RUNNING``. Runs without those tags (parent runs, older runs) are left alone. Nothing here depends on the learner: training backends hand over a
``log_metrics(dict, step)`` callable and, for SB3, :class:`MLflowOutputFormat`.
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import time
import warnings
from pathlib import Path
from typing import Any, Iterator, Mapping

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")   # its tqdm bars would fill the stage logs
os.environ.setdefault("MLFLOW_LOGGING_LEVEL", "WARNING")   # "Registered model ..." lines: the stage logs its own

import mlflow  # noqa: E402  (telemetry switch must be set before the import)

# MLflow's SQLite store maps its tables with a SQLAlchemy loader option that SQLAlchemy 2.x deprecates; the
# warning is MLflow's to fix (nothing here uses that option), and it would print in every stage's log.
warnings.filterwarnings("ignore", message=r".*``noload`` loader strategy is deprecated", module=r"mlflow\.")
from filelock import FileLock  # noqa: E402
from mlflow.entities import Metric  # noqa: E402
from stable_baselines3.common.logger import KVWriter  # noqa: E402

from pipeline.config import REPO_ROOT  # noqa: E402
from pipeline.io.errors import ConfigError  # noqa: E402
from pipeline.io.stage import StageInterrupted, process_alive, process_identity  # noqa: E402
from pipeline.settings.root import MlflowConfig, RunContext  # noqa: E402

#: Environment variables DVC sets for every stage command (``dvc/env.py``; ``DVC_ROOT`` is the parent project's
#: root also for experiments run in a temporary copy).
DVC_ROOT, DVC_STAGE = "DVC_ROOT", "DVC_STAGE"
DVC_EXP_NAME, DVC_EXP_BASELINE_REV = "DVC_EXP_NAME", "DVC_EXP_BASELINE_REV"
_TEMP_EXPS = (".dvc", "tmp", "exps")
#: Tag that identifies a parent run (a sweep, a seed group, one execution of a multi-run stage).
PARENT_KEY_TAG = "gla.parent_key"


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


class BufferedMetrics:
    """A ``log_metrics(dict, step)`` for run ``run_id`` that keeps the points and writes them when
    :meth:`flush` is called, a thousand per request (``MlflowClient.log_batch``; MLflow's limit per batch).

    Why not ``mlflow.log_metrics`` as the points come: the local SQLite store commits every call on its own,
    ~35 ms each, and a training logs its curves and checkpoints some 60 times per seed (11 s of the 5-seed flap4
    stage, issue 24). Each point keeps the time it was logged at (``timestamp``, ms since the epoch) and its
    step, so the run reads as if it had been logged live; only the writing waits.
    """

    BATCH = 1000

    def __init__(self, run_id: str):
        self.run_id = run_id
        self._points: list[Metric] = []

    def __call__(self, metrics: Mapping[str, Any], step: int | None = None) -> None:
        stamp = int(time.time() * 1000)
        self._points.extend(Metric(key, float(value), stamp, int(step or 0)) for key, value in metrics.items())

    def __len__(self) -> int:
        return len(self._points)

    def flush(self) -> None:
        """Write the points kept so far to the run (the current tracking store) and forget them."""
        points, self._points = self._points, []
        client = mlflow.MlflowClient()
        for start in range(0, len(points), self.BATCH):
            client.log_batch(self.run_id, metrics=points[start:start + self.BATCH])


@contextlib.contextmanager
def buffered_metrics(run_ids: list[str]) -> Iterator[list[BufferedMetrics]]:
    """One :class:`BufferedMetrics` per run, flushed when the block ends -- also when it fails (the curves
    of a failed training say how far it got; a failure to write them then does not hide the training's)."""
    buffers = [BufferedMetrics(run_id) for run_id in run_ids]
    try:
        yield buffers
    except BaseException:
        with contextlib.suppress(Exception):
            for buffer in buffers:
                buffer.flush()
        raise
    for buffer in buffers:
        buffer.flush()


# ---- where the store is --------------------------------------------------------------------------------
def project_root(cwd: str | os.PathLike | None = None, environ: Mapping[str, str] | None = None) -> Path:
    """The root of the project whose MLflow store the runs go to.

    In this order: ``DVC_ROOT`` (set by DVC for every stage it runs; for ``--temp`` and queued experiments it
    names the parent project, not the temporary copy); the folder above ``.dvc/tmp/exps/`` when ``cwd`` lies
    in such a copy; the nearest parent of ``cwd`` holding ``dvc.yaml`` and ``.dvc/``; the folder of the
    installed ``pipeline`` package.
    """
    environ = os.environ if environ is None else environ
    if environ.get(DVC_ROOT):
        return Path(environ[DVC_ROOT]).resolve()
    here = Path(cwd if cwd is not None else os.getcwd()).resolve()
    parts = here.parts
    for i in range(len(parts) - len(_TEMP_EXPS) + 1):
        if parts[i:i + len(_TEMP_EXPS)] == _TEMP_EXPS:
            return Path(*parts[:i])
    for folder in (here, *here.parents):
        if (folder / "dvc.yaml").is_file() and (folder / ".dvc").is_dir():
            return folder
    return REPO_ROOT


def is_server(uri: str) -> bool:
    """Whether ``uri`` is a tracking server (which has an artifact location of its own)."""
    return uri.split(":", 1)[0].lower() in ("http", "https", "databricks")


LOCAL_STORE = "sqlite:///mlflow.db"   # the fallback of ``mlflow.on_unreachable: local``, from the project root


class TrackingServerUnreachable(ConfigError):
    """The tracking server of ``MLFLOW_TRACKING_URI`` / ``mlflow.tracking_uri`` did not answer in
    ``mlflow.server_timeout_s``."""

    hint = ("start the server, point MLFLOW_TRACKING_URI elsewhere (unset: the local store), or set "
            "mlflow.on_unreachable=local to log to sqlite:///mlflow.db instead")


def server_answers(uri: str, timeout_s: float) -> str | None:
    """``None`` when the tracking server at ``uri`` answers an HTTP request for ``/health`` within ``timeout_s``
    [s] (any HTTP status counts: a proxy's 404 is an answer), else why not (refused, timed out, no such host)."""
    import socket
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(uri.rstrip("/") + "/health", timeout=timeout_s):
            return None
    except urllib.error.HTTPError:
        return None
    except urllib.error.URLError as error:
        reason = error.reason
        return f"timed out after {timeout_s:g} s" if isinstance(reason, socket.timeout) else str(reason)
    except (TimeoutError, socket.timeout):
        return f"timed out after {timeout_s:g} s"
    except (OSError, ValueError) as error:
        return str(error) or type(error).__name__


def tracking_uri(settings: MlflowConfig, root: Path | None = None) -> str:
    """The store: ``MLFLOW_TRACKING_URI`` if set, else ``mlflow.tracking_uri`` (the typed ``mlflow`` group
    ``settings``); a relative SQLite path is taken from ``root`` (default :func:`project_root`). Asks no server
    (:func:`reachable_tracking_uri` does)."""
    uri = os.environ.get("MLFLOW_TRACKING_URI") or str(settings.tracking_uri)
    prefix = "sqlite:///"
    if uri.startswith(prefix) and not uri[len(prefix):].startswith("/"):
        uri = prefix + str(((root or project_root()) / uri[len(prefix):]).resolve())
    return uri


def reachable_tracking_uri(settings: MlflowConfig, root: Path | None = None) -> str:
    """:func:`tracking_uri`, where a tracking server must answer within ``mlflow.server_timeout_s`` [s] (see the
    module docstring): otherwise :class:`TrackingServerUnreachable` naming the URI and the key it came from, or
    the local store :data:`LOCAL_STORE` with ``mlflow.on_unreachable: local`` (and a warning); ``settings``: the
    typed ``mlflow`` group."""
    uri = tracking_uri(settings, root)
    if uri.split(":", 1)[0].lower() not in ("http", "https"):
        return uri
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", str(max(1, round(settings.server_timeout_s))))
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    problem = server_answers(uri, settings.server_timeout_s)
    if problem is None:
        return uri
    key = "MLFLOW_TRACKING_URI" if os.environ.get("MLFLOW_TRACKING_URI") else "mlflow.tracking_uri"
    if settings.on_unreachable != "local":
        raise TrackingServerUnreachable(key, "tracking server", f"a server at {uri} answering within "
                                        f"mlflow.server_timeout_s = {settings.server_timeout_s:g} s", problem)
    warnings.warn(f"tracking server {uri} ({key}) does not answer ({problem}); logging to the local store "
                  f"{LOCAL_STORE} instead (mlflow.on_unreachable: local)", stacklevel=2)
    prefix = "sqlite:///"
    return prefix + str(((root or project_root()) / LOCAL_STORE[len(prefix):]).resolve())


def artifact_root(artifacts_dir: str, root: Path | None = None) -> Path:
    """The local artifact folder of a local store (``artifacts_dir``: ``train.mlflow_artifacts``, relative to the
    project root ``root``, default :func:`project_root`)."""
    return ((root or project_root()) / str(artifacts_dir)).resolve()


def _store_lock(uri: str) -> contextlib.AbstractContextManager:
    """A lock beside a SQLite store: two processes starting on a fresh store both try to create its schema,
    and one fails. Other stores need none."""
    prefix = "sqlite:///"
    if uri.startswith(prefix):
        db = Path(uri[len(prefix):])
        db.parent.mkdir(parents=True, exist_ok=True)
        return FileLock(str(db) + ".lock", timeout=300)
    return contextlib.nullcontext()


def use_experiment(uri: str, experiment: str, artifact_location: Path | None = None) -> str:
    """Point MLflow at ``uri`` and make ``experiment`` active, creating it if needed; returns its id.

    A new experiment in a local store gets ``artifact_location`` (the SQLite store has no default of its own);
    on a tracking server the server's default location (``mlflow-artifacts:``) is kept, so that artifacts go
    where the UI host can read them. Safe when parallel jobs start on a fresh store.
    """
    mlflow.set_tracking_uri(uri)
    with _store_lock(uri):
        existing = mlflow.get_experiment_by_name(experiment)
        if existing is not None:
            experiment_id = existing.experiment_id
        else:
            location = None if is_server(uri) or artifact_location is None \
                else Path(artifact_location).resolve().as_uri()
            experiment_id = mlflow.create_experiment(experiment, artifact_location=location)
    mlflow.set_experiment(experiment_id=experiment_id)
    close_orphaned_runs(experiment_id)
    return experiment_id


def process_tags() -> dict[str, str]:
    """The tags that let a later process see whether a run's process is still alive."""
    me = process_identity()
    return {"gla.host": str(me["host"]), "gla.pid": str(me["pid"]), "gla.process_start": str(me["started"])}


def close_orphaned_runs(experiment_id: str) -> list[str]:
    """Mark ``KILLED`` every ``RUNNING`` run of the experiment whose process (:func:`process_tags`) is gone;
    returns their ids. Runs without those tags are left alone."""
    import logging

    client = mlflow.MlflowClient()
    closed = []
    for run in client.search_runs([experiment_id], filter_string="attributes.status = 'RUNNING'"):
        tags = run.data.tags
        if "gla.pid" not in tags:
            continue
        started = tags.get("gla.process_start")
        owner = {"host": tags.get("gla.host"), "pid": tags["gla.pid"],
                 "started": None if started in (None, "None") else started}
        if owner["pid"] == str(os.getpid()) or process_alive(owner):
            continue
        client.set_terminated(run.info.run_id, status="KILLED")
        closed.append(run.info.run_id)
        logging.getLogger(__name__).warning("MLflow run %s (%s) was left RUNNING by the killed process %s; "
                                            "marked KILLED", run.info.run_id, run.info.run_name, owner["pid"])
    return closed


@contextlib.contextmanager
def _killed_when_interrupted(run: mlflow.ActiveRun) -> Iterator[mlflow.ActiveRun]:
    """End ``run`` ``KILLED`` on SIGINT/SIGTERM (MLflow's own context ends it ``FAILED`` on other errors)."""
    try:
        yield run
    except (KeyboardInterrupt, StageInterrupted):
        mlflow.end_run(status="KILLED")
        raise


# ---- what a run is ----------------------------------------------------------------------------------------
def _git_head(root: Path) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def dvc_context(cwd: str | os.PathLike | None = None, environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The tags that say how DVC ran this process (see the module docstring); empty values are left out."""
    environ = os.environ if environ is None else environ
    here = Path(cwd if cwd is not None else os.getcwd()).resolve()
    in_temp_copy = any(here.parts[i:i + 3] == _TEMP_EXPS for i in range(len(here.parts)))
    exp = environ.get(DVC_EXP_NAME, "")
    tags = {"dvc.stage": environ.get(DVC_STAGE, ""), "dvc.exp.name": exp,
            "dvc.exp.baseline_rev": environ.get(DVC_EXP_BASELINE_REV, "") if exp else "",
            "dvc.executor": "tempdir" if in_temp_copy else "workspace" if exp else "none"}
    commit = tags["dvc.exp.baseline_rev"] or _git_head(here) or ""
    tags["mlflow.source.git.commit"] = commit
    return {k: v for k, v in tags.items() if v}


def run_name(stage: str, *parts: Any, exp: str | None = None) -> str:
    """``train flap4 seed0 <exp>``: stage, the run's distinguishing parts, and the DVC experiment if any."""
    exp = os.environ.get(DVC_EXP_NAME) if exp is None else exp
    return " ".join(str(p) for p in (stage, *parts, exp) if p not in (None, ""))


def run_tags(run: RunContext, stage: str, actuator_set: str | None = None,
             extra: Mapping[str, Any] | None = None) -> dict:
    """All tags of a stage's run: stage, DVC context, config hash and seed (of ``run``), actuator set, and
    ``extra``."""
    tags = {"stage": stage, **dvc_context(), "config_hash": run.config_hash, **process_tags()}
    if run.seed is not None:
        tags["seed"] = str(run.seed)
    if actuator_set is not None:
        tags["actuator_set"] = actuator_set
    tags.update({k: str(v) for k, v in (extra or {}).items()})
    return tags


def quote(value: str) -> str:
    """``value`` as a string literal of MLflow's search syntax (which has no escapes: the other quote is used)."""
    if "'" not in value:
        return f"'{value}'"
    if '"' in value:
        raise ValueError(f"MLflow search: a value with both quote characters cannot be searched for: {value!r}")
    return f'"{value}"'


def parent_run(experiment_id: str, key: str, name: str, tags: Mapping[str, str] | None = None,
               parent_run_id: str | None = None) -> str:
    """Id of the parent run identified by ``key`` (tag :data:`PARENT_KEY_TAG`) in ``experiment_id``, created
    (named ``name``, with ``tags``, itself under ``parent_run_id`` if given) when no run has that key yet.

    Parallel jobs of one sweep call this with the same key; the store lock makes one of them create it.
    """
    client = mlflow.MlflowClient()
    uri = mlflow.get_tracking_uri()
    with _store_lock(uri):
        found = client.search_runs([experiment_id], filter_string=f"tags.`{PARENT_KEY_TAG}` = {quote(key)}",
                                   max_results=1)
        if found:
            return found[0].info.run_id
        all_tags = {PARENT_KEY_TAG: key, **{k: str(v) for k, v in (tags or {}).items()}}
        if parent_run_id:
            all_tags["mlflow.parentRunId"] = parent_run_id
        return client.create_run(experiment_id, run_name=name, tags=all_tags).info.run_id


@contextlib.contextmanager
def stage_run(run_context: RunContext, stage: str, name_parts: tuple = (), *, experiment: str | None = None,
              actuator_set: str | None = None, tags: Mapping[str, Any] | None = None,
              parent_run_id: str | None = None, root: Path | None = None) -> Iterator[mlflow.ActiveRun]:
    """Open the MLflow run of one stage execution in the project's store (see the module docstring).

    ``run_context``: what the run records of the config (:func:`pipeline.config.run_context`). ``experiment``
    defaults to ``mlflow.experiment``. Opened while another run is active, the run is its
    child (same experiment). A run already created by the caller and handed over in ``MLFLOW_RUN_ID`` (a sweep
    job's) is resumed: it keeps its name and gets the stage's tags. Before a top-level run starts, the runs of
    finished DVC experiments get their commit (:func:`link_experiments`).
    """
    active = mlflow.active_run()
    all_tags = run_tags(run_context, stage, actuator_set, tags)
    if parent_run_id:
        all_tags["mlflow.parentRunId"] = parent_run_id
    if active is not None:  # a child of the active run, in its experiment
        with mlflow.start_run(experiment_id=active.info.experiment_id, run_name=run_name(stage, *name_parts),
                              tags=all_tags, nested=True) as run, _killed_when_interrupted(run):
            yield run
        return
    root = root or project_root()
    uri = reachable_tracking_uri(run_context.mlflow, root)
    experiment_id = use_experiment(uri, str(experiment or run_context.mlflow.experiment),
                                   artifact_root(run_context.artifacts_dir, root))
    link_experiments(uri, root)
    if os.environ.get("MLFLOW_RUN_ID"):
        with mlflow.start_run() as run, _killed_when_interrupted(run):
            mlflow.set_tags(all_tags)
            yield run
        return
    with mlflow.start_run(experiment_id=experiment_id, run_name=run_name(stage, *name_parts),
                          tags=all_tags) as run, _killed_when_interrupted(run):
        yield run


# ---- linking runs to DVC experiment commits ---------------------------------------------------------------
_EXP_REF = re.compile(r"^refs/exps/([0-9a-f]{2})/([0-9a-f]{38})/(.+)$")


def experiment_commits(root: Path) -> dict[tuple[str, str], str]:
    """``{(baseline commit, experiment name): experiment commit}`` of the DVC experiments in ``root``'s git
    repository (DVC keeps each as ``refs/exps/<baseline[:2]>/<baseline[2:]>/<name>``)."""
    try:
        done = subprocess.run(["git", "-C", str(root), "for-each-ref", "refs/exps",
                               "--format=%(refname) %(objectname)"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return {}
    commits = {}
    for line in done.stdout.splitlines() if done.returncode == 0 else ():
        ref, _, sha = line.partition(" ")
        match = _EXP_REF.match(ref)
        if match:
            commits[(match[1] + match[2], match[3])] = sha
    return commits


def link_experiments(uri: str, root: Path) -> int:
    """Tag ``dvc.exp.rev`` (the experiment's commit) on every run in the store whose experiment DVC has
    committed since; returns how many runs were tagged. Cheap when there is nothing to do."""
    commits = experiment_commits(root)
    if not commits:
        return 0
    client = mlflow.MlflowClient(uri)
    experiment_ids = [e.experiment_id for e in client.search_experiments()]
    if not experiment_ids:
        return 0
    tagged = 0
    for run in client.search_runs(experiment_ids, filter_string="tags.`dvc.exp.name` LIKE '%'", max_results=5000):
        t = run.data.tags
        sha = commits.get((t.get("dvc.exp.baseline_rev", ""), t.get("dvc.exp.name", "")))
        if sha and t.get("dvc.exp.rev") != sha:
            client.set_tag(run.info.run_id, "dvc.exp.rev", sha)
            tagged += 1
    return tagged


# ---- parameters ---------------------------------------------------------------------------------------------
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


def main(argv: list[str] | None = None) -> None:
    """``python -m pipeline.control.tracking link``: tag the runs of finished DVC experiments with their commit."""
    import argparse

    from pipeline.config import load_settings

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("command", choices=["link"])
    parser.parse_args(argv)
    root = project_root()
    uri = reachable_tracking_uri(load_settings(root / "params.yaml").mlflow, root)
    print(f"{link_experiments(uri, root)} runs tagged with their DVC experiment's commit in {uri}")


if __name__ == "__main__":
    main()
