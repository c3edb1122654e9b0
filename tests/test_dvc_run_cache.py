"""Under ``dvc repro`` (a toy project with the project's stage runner): a failed stage leaves the previous outputs
(put back from DVC's cache, since no output is ``persist``), and DVC's run-cache restores a stage for a
parameter value it has seen before instead of running it."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pipeline.config import REPO_ROOT

pytestmark = pytest.mark.slow     # ~15 s of dvc commands; .ci/run's third job

STAGE = textwrap.dedent("""
    import json, sys, yaml
    from pipeline.io.errors import ConfigError
    from pipeline.io.stage import Stage, stage_main

    def run():
        value = yaml.safe_load(open("params.yaml"))["value"]
        if value < 0:
            raise ConfigError("value", "value", "a number >= 0", str(value))
        with Stage("make", dirs=["out"], files=["metrics.json"], timings_dir="timings") as stage:
            (stage.out("out") / "data.txt").write_text(f"value {value}\\n")
            stage.out("metrics.json").write_text(json.dumps({"value": value}))
        print("ran with value", value)

    stage_main("make", run)
""")

DVC_YAML = textwrap.dedent("""
    stages:
      make:
        cmd: python make.py
        deps: [make.py]
        params: [value]
        outs: [out]
        metrics:
          - metrics.json:
              cache: false
""")


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DVC_")}
    env["PYTHONPATH"] = str(REPO_ROOT)
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"
    env.update(GIT_AUTHOR_NAME="t", GIT_COMMITTER_NAME="t", GIT_AUTHOR_EMAIL="t@t.invalid",
               GIT_COMMITTER_EMAIL="t@t.invalid")
    return env


def _run(args, cwd, ok=True):
    done = subprocess.run(args, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=300)
    assert (done.returncode == 0) == ok, f"{args}: {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done.stdout + done.stderr


def test_a_failed_stage_keeps_its_outputs_and_the_run_cache_skips_a_seen_value(tmp_path):
    (tmp_path / "make.py").write_text(STAGE)
    (tmp_path / "dvc.yaml").write_text(DVC_YAML)
    (tmp_path / "params.yaml").write_text("value: 1\n")
    _run(["git", "init", "-q"], tmp_path)
    _run([sys.executable, "-m", "dvc", "init", "-q"], tmp_path)
    assert "ran with value 1" in _run([sys.executable, "-m", "dvc", "repro"], tmp_path)
    _run(["git", "add", "-A"], tmp_path)
    _run(["git", "commit", "-qm", "value 1"], tmp_path)
    before = {p: (tmp_path / p).read_bytes() for p in ("out/data.txt", "metrics.json")}

    (tmp_path / "params.yaml").write_text("value: -1\n")
    log = _run([sys.executable, "-m", "dvc", "repro"], tmp_path, ok=False)
    assert "make: value: field 'value': expected a number >= 0, found -1" in log
    assert "previous outputs restored" in log
    assert {p: (tmp_path / p).read_bytes() for p in before} == before          # the previous generation

    (tmp_path / "params.yaml").write_text("value: 2\n")
    assert "ran with value 2" in _run([sys.executable, "-m", "dvc", "repro"], tmp_path)
    (tmp_path / "params.yaml").write_text("value: 1\n")
    log = _run([sys.executable, "-m", "dvc", "repro"], tmp_path)
    assert "ran with value" not in log and "is cached - skipping run" in log     # DVC's run-cache
    assert {p: (tmp_path / p).read_bytes() for p in before} == before
