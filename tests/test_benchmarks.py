"""Benchmarks that run (issue 23): every script in benchmarks/ has a ``--smoke`` mode, CI runs each of them after
its tiny-profile ``dvc repro``, and the ones that need no pipeline outputs run here too."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HELPER_MODULES = {"static_gain_setup.py",          # imported by the gate benchmarks, not run on its own
                  "sbx_peer.py"}                   # bench_train.py's SBX backend (the optional extra)


def _scripts() -> list[str]:
    return sorted(p.name for p in (ROOT / "benchmarks").glob("*.py") if p.name not in HELPER_MODULES)


def test_every_benchmark_script_has_a_smoke_mode_that_ci_runs():
    without = [name for name in _scripts() if "--smoke" not in (ROOT / "benchmarks" / name).read_text()]
    assert without == []
    ci = (ROOT / ".ci" / "run").read_text()
    # .ci/run runs every benchmarks/*.py that has a --smoke mode, after the pipeline job's dvc repro
    assert re.search(r'python "benchmarks/\$bench" --smoke', ci) and "benchmark_scripts" in ci
    listed = subprocess.run(["bash", "-c", "cd benchmarks && grep -l -- '--smoke' -- *.py | sort"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.split()
    assert listed == _scripts()


def _smoke(name: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, f"benchmarks/{name}", "--smoke"], cwd=ROOT, capture_output=True,
                          text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


@pytest.mark.slow
def test_the_training_benchmark_reports_both_learners_on_the_default_config():
    """``fast_rates`` called the fast learner's update without the observation perturbation that the default
    config's smoothness terms need: ``ValueError`` before any number."""
    result = _smoke("bench_train.py")
    for learner in ("sb3", "fast"):
        assert result[learner]["updates_per_s"] > 0 and result[learner]["collect_env_steps_per_s"] > 0
    assert result["fast_ensemble"]["seeds"] == 2 and result["speedup_vs_sb3_predicted"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bench_actuators.py", "bench_env.py", "bench_model.py", "bench_verify.py"])
def test_benchmarks_that_need_no_pipeline_outputs_run_in_their_smoke_mode(name):
    result = _smoke(name)
    assert result and all(v is None or not isinstance(v, float) or v == v for v in result.values())   # no NaN
