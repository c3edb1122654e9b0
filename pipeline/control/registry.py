"""The model registry's meaning: what each registered version of ``gla-<set>`` is, and which one is the champion.

Every training registers its exported policy as a new version of ``gla-<actuator set>``
(:func:`pipeline.control.deploy.log_policy_model`); :func:`describe_version` then tags the version with where it
came from and :func:`alias_for` decides which alias, if any, it takes:

=====================================================  ==================================================
the training ran as                                     alias
=====================================================  ==================================================
``dvc repro`` in the workspace, sources at a commit     ``champion`` (:data:`CHAMPION`): the policy that the
(nothing in :data:`SOURCES` differs from ``HEAD``)      workspace's default run exported, ``data/policies/<set>``
``dvc exp run`` (workspace, ``--temp`` or the queue)    ``exp-<experiment name>`` (that experiment's policy)
a Hydra sweep job (:mod:`pipeline.sweep`)               none (tags ``sweep``, ``sweep_job`` find it)
anything else (a direct ``python -m ...``, edited       none (tag ``gla.alias_reason`` says why)
sources)
=====================================================  ==================================================

so ``mlflow.pyfunc.load_model("models:/gla-flap4@champion")`` is the workspace's policy, whatever experiments and
sweeps trained since; ``models:/gla-flap4/latest`` is merely whatever trained last.

Tags of a version (:data:`VERSION_TAGS`): ``dvc_experiment``, ``commit``, ``config_hash``, ``actuator_set``,
``seed``, ``gates_passed`` (``true``/``false``/``n/a`` when the policy was not selected by the gates),
``run_kind`` (``repro``, ``experiment``, ``sweep``, ``direct``), ``sources_clean``, ``mlflow_run_id``.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import Mapping

CHAMPION = "champion"
"""Alias of the version exported by the workspace's ``dvc repro`` on a clean commit."""

SOURCES = ("pipeline", "conf", "params.yaml", "dvc.yaml", "pyproject.toml", "constraints.txt")
"""What makes a policy (code, configuration, pipeline definition, pins): the workspace is "on a clean commit"
when none of them differs from ``HEAD`` (outputs, ``dvc.lock`` and ``metrics/`` change during a repro)."""

VERSION_TAGS = ("dvc_experiment", "commit", "config_hash", "actuator_set", "seed", "gates_passed", "run_kind",
                "sources_clean", "mlflow_run_id", "sweep", "sweep_job")


def sources_clean(root: str | Path) -> bool:
    """Whether every path of :data:`SOURCES` under ``root`` is as committed at ``HEAD`` (untracked files
    included); False outside a git repository."""
    try:
        done = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=normal", "--",
                               *SOURCES], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0 and done.stdout.strip() == ""


def run_kind(run_tags: Mapping[str, str]) -> str:
    """``sweep``, ``experiment``, ``repro`` or ``direct``, from the run's tags (:mod:`pipeline.control.tracking`)."""
    if run_tags.get("sweep"):
        return "sweep"
    if run_tags.get("dvc.exp.name"):
        return "experiment"
    if run_tags.get("dvc.stage") and run_tags.get("dvc.executor", "none") == "none":
        return "repro"
    return "direct"


def _alias_safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "-", name)


def alias_for(run_tags: Mapping[str, str], clean: bool) -> tuple[str | None, str]:
    """The alias a version registered by a run with ``run_tags`` takes (or None) and why."""
    kind = run_kind(run_tags)
    if kind == "repro":
        if clean:
            return CHAMPION, "dvc repro of the workspace on a clean commit"
        return None, f"dvc repro with edited sources ({', '.join(SOURCES)} differ from HEAD)"
    if kind == "experiment":
        return f"exp-{_alias_safe(run_tags['dvc.exp.name'])}", "DVC experiment"
    if kind == "sweep":
        return None, "sweep job (find it by the tags sweep and sweep_job)"
    return None, "not run by dvc repro or dvc exp run"


def describe_version(run_tags: Mapping[str, str], *, gates_passed: bool | None, run_id: str | None,
                     clean: bool) -> dict[str, str]:
    """The tags of a registered version (:data:`VERSION_TAGS`) from its run's tags."""
    tags = {"dvc_experiment": run_tags.get("dvc.exp.name", ""), "commit": run_tags.get("mlflow.source.git.commit", ""),
            "config_hash": run_tags.get("config_hash", ""), "actuator_set": run_tags.get("actuator_set", ""),
            "seed": run_tags.get("exported_seed", run_tags.get("seed", "")),
            "gates_passed": "n/a" if gates_passed is None else str(bool(gates_passed)).lower(),
            "run_kind": run_kind(run_tags), "sources_clean": str(bool(clean)).lower(), "mlflow_run_id": run_id or "",
            "sweep": run_tags.get("sweep", ""), "sweep_job": run_tags.get("sweep_job", "")}
    return {k: v for k, v in tags.items() if v != ""}


def tag_and_alias(name: str, version: str | int, run_tags: Mapping[str, str], *, gates_passed: bool | None,
                  run_id: str | None, root: str | Path, client=None) -> str | None:
    """Tag version ``version`` of registered model ``name`` (:func:`describe_version`) and give it its alias
    (:func:`alias_for`; the alias moves from any older version). Returns the alias or None."""
    import mlflow

    client = client or mlflow.MlflowClient()
    clean = sources_clean(root)
    alias, reason = alias_for(run_tags, clean)
    for key, value in {**describe_version(run_tags, gates_passed=gates_passed, run_id=run_id, clean=clean),
                       "gla.alias_reason": reason}.items():
        client.set_model_version_tag(name, str(version), key, value)
    if alias is not None:
        client.set_registered_model_alias(name, alias, str(version))
    return alias
