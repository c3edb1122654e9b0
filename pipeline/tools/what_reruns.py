"""Which stages ``dvc exp run -S <overrides>`` would rerun, without running anything and without writing a file.

``python -m pipeline.tools.what_reruns [-S OVERRIDE ...]`` composes ``conf/`` plus the overrides (as DVC's Hydra
composition does before an experiment), compares every stage's parameters with the values ``dvc.lock`` recorded
for it, adds the stages DVC already finds out of date in the workspace (``dvc status``: changed code or data),
and prints those stages with the reason, then the stages downstream of them (they rerun when an upstream output
changes, or come back from DVC's run-cache when it has seen their inputs before).

Why not ``dvc exp run --dry``: it implies ``--temp``, and the temporary copy has none of the workspace's outputs,
so it stops at the first stage whose dependency is a stage output ("No such file or directory", an open DVC
issue, treeverse/dvc#10135); ``--allow-missing`` gets one stage further and stops at the first directory
dependency. Exit status: 0, also when something would rerun; 2 for an override Hydra rejects.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

_MISSING = object()


@dataclass
class RerunPlan:
    """The stages an experiment would rerun: ``changed`` (stage -> reasons) and ``downstream`` (in DAG order)."""

    changed: dict[str, list[str]] = field(default_factory=dict)
    downstream: list[str] = field(default_factory=list)
    unchanged: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        out = [f"rerun     {stage}: {'; '.join(reasons)}" for stage, reasons in self.changed.items()]
        out += [f"downstream {stage}: reruns if an upstream output changes (or restored from the run-cache)"
                for stage in self.downstream]
        out += [f"skipped   {stage}" for stage in self.unchanged]
        return out


def _lookup(tree: Mapping, dotted: str):
    """``tree["a"]["b"]`` for ``"a.b"``, or ``_MISSING``."""
    node = tree
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return _MISSING
        node = node[part]
    return node


def _differences(recorded, composed, prefix: str) -> list[str]:
    """The dotted keys under ``prefix`` whose composed value differs from the recorded one."""
    if isinstance(recorded, Mapping) and isinstance(composed, Mapping):
        keys = sorted(set(recorded) | set(composed), key=str)
        return [d for k in keys for d in _differences(recorded.get(k, _MISSING), composed.get(k, _MISSING),
                                                        f"{prefix}.{k}")]
    return [] if recorded == composed else [prefix]


def changed_parameters(lock: Mapping, composed: Mapping, params_file: str = "params.yaml") -> dict[str, list[str]]:
    """Stage -> the parameter keys whose composed value differs from ``dvc.lock``'s record (``lock``: the parsed
    ``dvc.lock``; ``composed``: the composed config as plain containers)."""
    changed = {}
    for stage, entry in lock.get("stages", {}).items():
        recorded = (entry.get("params") or {}).get(params_file) or {}
        keys = [d for key, value in recorded.items() for d in _differences(value, _lookup(composed, key), key)]
        if keys:
            changed[stage] = keys
    return changed


def rerun_plan(overrides: Sequence[str], root: Path) -> RerunPlan:
    """The :class:`RerunPlan` of ``dvc exp run -S <overrides>`` in the DVC project at ``root`` (read only)."""
    import networkx as nx
    from dvc.repo import Repo
    from dvc.utils.serialize import load_yaml
    from omegaconf import OmegaConf

    from pipeline.config import compose_config

    composed = OmegaConf.to_container(compose_config(list(overrides)), resolve=True)
    lock_file = root / "dvc.lock"
    # DVC's own YAML 1.2 reader: PyYAML (YAML 1.1) reads dvc.lock's `1e-05` as a string
    lock = load_yaml(str(lock_file)) if lock_file.exists() else {}
    by_params = changed_parameters(lock, composed)
    # inside the project, so that stage addresses are plain names ("train@flap4", as dvc.lock has them); DVC's
    # own deprecation warnings (pygtrie's _NoneStep.value, inside dvc.repo) are not the user's to act on
    with contextlib.chdir(root), warnings.catch_warnings(), Repo(str(root)) as repo:
        warnings.simplefilter("ignore", DeprecationWarning)
        graph = repo.index.graph                     # edges: stage -> the stages it depends on
        stages = {stage.addressing: stage for stage in graph.nodes}
        order = [s.addressing for s in reversed(list(nx.topological_sort(graph)))]
        recorded = set(lock.get("stages", {}))
        workspace_status = repo.status()              # stage -> what DVC finds changed in the workspace
        plan = RerunPlan()
        for name in order:
            reasons = []
            if name not in recorded:
                reasons.append("never ran (no entry in dvc.lock)")
            if name in by_params:
                shown = by_params[name][:4]
                more = len(by_params[name]) - len(shown)
                reasons.append("parameters " + ", ".join(shown) + (f" and {more} more" if more > 0 else ""))
            for item in workspace_status.get(name, []):
                if isinstance(item, Mapping):
                    for kind, paths in item.items():
                        if kind != "changed params":              # the composed params are judged above
                            reasons.append(f"{kind}: {', '.join(sorted(map(str, paths)))}")
                elif isinstance(item, str):
                    reasons.append(item)
            if reasons:
                plan.changed[name] = reasons
        for name in order:
            upstream = {stage.addressing for stage in nx.descendants(graph, stages[name])}
            if name not in plan.changed and upstream & set(plan.changed):
                plan.downstream.append(name)
        plan.unchanged = [n for n in order if n not in plan.changed and n not in plan.downstream]
    return plan


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-S", "--set-param", dest="overrides", action="append", default=[],
                        help="a Hydra override, as for `dvc exp run -S` (repeatable)")
    parser.add_argument("--root", type=Path, default=Path("."), help="the DVC project (default: here)")
    args = parser.parse_args(argv)
    from hydra.errors import HydraException

    from pipeline.io.errors import ConfigError

    try:
        plan = rerun_plan(args.overrides, args.root.resolve())
    except (ConfigError, HydraException) as err:   # a bad override or value: one line, as the stages say it
        print(f"what_reruns: {err}", file=sys.stderr)
        return 2
    print("\n".join(plan.lines()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
