"""The SBX peer of the training benchmark (issue 24): an optional extra (``bench-sbx``), so ``bench_train.py``
imports neither sbx nor jax unless its ``sbx`` backend is asked for and installed, skips it with a message when it is
not, and the SBX actor's adapter reproduces SBX's deterministic action. The tests that import sbx are slow (JAX's
start-up and compilation) and skip without the extra; the default suite never imports sbx or jax."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SBX_INSTALLED = importlib.util.find_spec("sbx") is not None      # finds the module without importing it


def _python(code: str, block_sbx: bool, tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    """``code`` (or, with ``args``, the script) in a fresh interpreter; ``block_sbx``: as if sbx were not
    installed (a sitecustomize puts None for it in sys.modules, so importing it raises ModuleNotFoundError)."""
    path = [str(ROOT), str(ROOT / "benchmarks")]
    if block_sbx:
        (tmp_path / "sitecustomize.py").write_text('import sys\nsys.modules["sbx"] = None\n')
        path.insert(0, str(tmp_path))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    command = [sys.executable, *args] if args else [sys.executable, "-c", code]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env, timeout=300)


def test_the_training_benchmark_imports_neither_sbx_nor_jax_by_itself(tmp_path):
    done = _python("import sys, bench_train\n"
                   "print(sorted(m for m in ('sbx', 'jax', 'flax', 'optax') if sys.modules.get(m) is not None))\n"
                   "print(bench_train.sbx_available())", True, tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    imported, available = done.stdout.split("\n")[:2]
    assert imported == "[]"          # importing the benchmark loads no JAX
    assert available == "False"      # and without sbx the backend is unavailable (not an error)


def test_the_default_suite_does_not_import_sbx_or_jax():
    """Only the slow tests below import sbx; every other test module keeps off the extra."""
    offenders = [p.name for p in (ROOT / "tests").glob("test_*.py") if p.name != Path(__file__).name
                 and any(f"import {m}" in p.read_text() for m in ("sbx", "jax", "flax", "sbx_peer"))]
    assert offenders == []
    assert "bench-sbx" in (ROOT / "pyproject.toml").read_text()


@pytest.mark.slow
def test_the_smoke_run_without_sbx_skips_it_with_a_message(tmp_path):
    done = _python("", True, tmp_path, "benchmarks/bench_train.py", "--smoke", "--backends", "fast,sbx")
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout)
    assert result["backends"] == ["fast"] and "sbx-rl is not installed" in result["skipped"]["sbx"]
    assert "bench-sbx" in done.stderr and result["fast"]["updates_per_s"] > 0


@pytest.mark.slow
@pytest.mark.skipif(not SBX_INSTALLED, reason="sbx-rl not installed (the optional extra bench-sbx)")
def test_the_smoke_run_with_sbx_reports_its_rates(tmp_path):
    done = _python("", False, tmp_path, "benchmarks/bench_train.py", "--smoke", "--backends", "fast,sbx")
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout)
    assert result["sbx"]["updates_per_s"] > 0 and result["sbx"]["collect_env_steps_per_s"] > 0
    assert result["speedup_vs_sbx_predicted"] > 0


@pytest.mark.slow
@pytest.mark.skipif(not SBX_INSTALLED, reason="sbx-rl not installed (the optional extra bench-sbx)")
def test_the_sbx_actor_adapter_reproduces_sbx_deterministic_actions():
    """The SACNumpyActor built from the SBX actor's weights (what the benchmark evaluates on the linear plant)
    gives SBX's ``predict(deterministic=True)`` to float32 round-off, for the odd actor of the default config and
    for the plain one, after some learning (the weights away from their initialisation)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import sbx_peer

    from pipeline.config import compose_config
    from pipeline.control.env import GLAVecEnv, training_plant
    from pipeline.config import training_settings
    from pipeline.control.task import task_for
    from pipeline.control.training import schedule_from_config
    from pipeline.model.toy import toy_ase_model

    model = toy_ase_model()
    for odd in (True, False):
        cfg = compose_config([f"train.sac.odd_actor={str(odd).lower()}", "train.sac.learning_starts=200"])
        task = task_for(training_settings(cfg), model.dt, "flap4")
        schedule = schedule_from_config(cfg.train)
        env = GLAVecEnv([training_plant(model, task)], task, schedule.n_envs)
        agent = sbx_peer.build_sbx_agent(cfg.train, env, schedule, seed=3)
        assert agent.batch_size == int(cfg.train.sac.batch_size) and agent.gamma == float(cfg.train.sac.gamma)
        agent.learn(total_timesteps=2000)
        assert agent._n_updates > 0
        actor = sbx_peer.numpy_actor_from_sbx(agent, task)
        obs = np.random.default_rng(0).normal(size=(64, env.observation_space.shape[0])).astype(np.float32)
        expected, _ = agent.predict(obs, deterministic=True)
        np.testing.assert_allclose(actor.action(obs), expected, atol=2e-6)
        if odd:   # the odd actor commands nothing without a measured disturbance
            np.testing.assert_allclose(agent.predict(np.zeros((1, obs.shape[1]), np.float32),
                                                     deterministic=True)[0], 0.0, atol=1e-7)
