"""The whole pipeline's time, stage by stage and part by part, beside the committed run's (issue 24).

``python benchmarks/bench_pipeline.py [--profile ci] [--targets STAGE ...] [--cold] [--keep]`` copies this
checkout (committed history plus the working tree, as CI does) into a temporary folder, composes the profile
there (default: the committed ``params.yaml`` as it is), runs ``dvc repro --force`` (every stage, or
``--targets`` and what they need) and prints JSON:

- ``repro_wall_s`` and ``repro_cpu_s`` (CPU of every process DVC started), the machine's CPU count and load
  average before and after (the machines are shared: quote the load with the numbers);
- per stage: ``stage_wall_s``, ``startup_s`` (process start to the stage's start: imports, config, numba's
  cache), ``cpu_s``, ``compile_s`` (numba's compilation in the stage's process: ~0 with a warm cache), the
  stage's own parts (train: ``learning_wall_s``, of it ``learning_update_wall_s``, ``checkpoint_gates_wall_s``,
  ``gate_worker_compile_s`` (the gate worker's compilation) and ``parts_s``: ``evaluation_s``, ``export_s``,
  ``figures_s``, ``mlflow_s``; verify: ``scenario_wall_s``; others' ``parts_s``), and the committed run's
  ``stage_wall_s`` with the ratio;
- the sum over stages, beside the committed sum.

``--cold`` gives numba and the frequency-response memo empty folders (a first run on a new machine); by default
they are the user's (what a user's second run sees). ``--smoke``: the tiny profile, the ``rig`` and ``identify``
stages only (seconds; CI runs it).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))   # run as a script from anywhere: the checkout's pipeline package

from pipeline.tools.checkout_copy import project_copy  # noqa: E402


def committed_timings(repo: Path) -> dict[str, dict]:
    """The committed run's ``metrics/timings/<stage>.json`` (git HEAD), by stage name."""
    names = subprocess.run(["git", "-C", str(repo), "ls-tree", "--name-only", "HEAD", "metrics/timings/"],
                           capture_output=True, text=True).stdout.split()
    out = {}
    for name in names:
        shown = subprocess.run(["git", "-C", str(repo), "show", f"HEAD:{name}"], capture_output=True, text=True)
        if shown.returncode == 0:
            try:
                data = json.loads(shown.stdout)
            except json.JSONDecodeError:
                continue
            if "stage" in data:
                out[data["stage"]] = data
    return out


def stage_parts(timings: dict) -> dict:
    """The parts a stage recorded beside its wall time (the keys the stages write to their timings file)."""
    keep = ("learning_wall_s", "learning_update_wall_s", "checkpoint_gates_wall_s", "train_wall_s", "scenario_wall_s",
            "compile_s", "gate_worker_compile_s", "parts_s")
    return {k: timings[k] for k in keep if k in timings}


def run_repro(root: Path, targets: list[str], env: dict) -> tuple[float, float, str]:
    """``dvc repro --force`` in ``root``: wall time, CPU time of the processes it started [s], and its log."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "dvc", "repro", "--force", *targets], cwd=root, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode != 0:
        raise SystemExit(f"dvc repro failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    return wall, cpu, done.stdout + done.stderr


def measure(profile: str | None, targets: list[str], cold: bool, keep: bool) -> dict:
    work = Path(tempfile.mkdtemp(prefix="gla-bench-pipeline-"))
    root = project_copy(work / "checkout", REPO)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("DVC_", "MLFLOW_RUN_ID")) and k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(root), MLFLOW_DISABLE_TELEMETRY="true", MLFLOW_TRACKING_URI=f"sqlite:///{root}/mlflow.db")
    if cold:
        env.update(NUMBA_CACHE_DIR=str(work / "numba"), GLA_RESPONSE_CACHE_DIR=str(work / "responses"))
    if profile:
        subprocess.run([sys.executable, "-m", "pipeline.config", "compose", f"+profile={profile}"], cwd=root, env=env,
                       check=True, capture_output=True)
    load_before = os.getloadavg()
    wall, cpu, _ = run_repro(root, targets, env)
    load_after = os.getloadavg()
    committed = committed_timings(REPO)
    stages = {}
    for path in sorted((root / "metrics" / "timings").glob("*.json")):
        timings = json.loads(path.read_text())
        if "stage" not in timings or path.name == "pipeline.json":
            continue
        name = timings["stage"]
        if path.stat().st_mtime < time.time() - wall - 5:   # not rewritten by this run (a target's sibling)
            continue
        entry = {"stage_wall_s": timings.get("stage_wall_s"), "startup_s": timings.get("startup_s"),
                 "cpu_s": timings.get("cpu_s"), **stage_parts(timings)}
        before = committed.get(name, {}).get("stage_wall_s")
        if before and not profile:
            entry["committed_stage_wall_s"] = before
            entry["ratio_to_committed"] = round(entry["stage_wall_s"] / before, 3) if entry["stage_wall_s"] else None
        stages[name] = entry
    total = sum(e["stage_wall_s"] or 0.0 for e in stages.values())
    result = {"machine": {"cpus": os.cpu_count(), "load_before": [round(x, 2) for x in load_before],
                          "load_after": [round(x, 2) for x in load_after]},
              "profile": profile or "committed params.yaml", "targets": targets or "all", "cold_caches": cold,
              "repro_wall_s": round(wall, 2), "repro_cpu_s": round(cpu, 2),
              "stage_wall_s_total": round(total, 2), "stages": stages}
    if not profile and not targets:
        result["committed_stage_wall_s_total"] = round(sum(t.get("stage_wall_s", 0.0) for t in committed.values()
                                                           if t.get("stage") in stages), 2)
    if keep:
        result["copy"] = str(root)
    else:
        subprocess.run(["rm", "-rf", str(work)], check=False)
    return result


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", help="compose this profile (conf/profile/<name>.yaml) first, e.g. ci")
    parser.add_argument("--targets", nargs="*", default=[], help="stages to run (default: all)")
    parser.add_argument("--cold", action="store_true", help="empty numba and response-memo folders")
    parser.add_argument("--keep", action="store_true", help="keep the copy (its path is printed)")
    parser.add_argument("--smoke", action="store_true", help="tiny profile, rig and identify only (CI)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.profile, args.targets = args.profile or "ci", args.targets or ["rig", "identify"]
    print(json.dumps(measure(args.profile, args.targets, args.cold, args.keep), indent=2))


if __name__ == "__main__":
    main()
