"""Stage ``policy_latency``: time one single-observation inference of each exported actor form.

Usage: ``python -m pipeline.control.latency`` -> ``<paths.metrics>/timings/policy_latency.json`` with, per
actuator set of ``train.actuator_sets`` that has a trained policy, the median time [us] of one call of the NumPy
controller (physical observation in, rad out) and of the TorchScript module (one thread, no autograd), and
``stage_wall_s``. Latencies change from run to run and machine to machine, so they are timings, not DVC metrics.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, load_params
from pipeline.control.controller import load_controller
from pipeline.io.stage import Stage, stage_main


def median_call_time_us(call, n_calls: int = 2000, n_repeats: int = 7) -> float:
    """Median over ``n_repeats`` of the mean time of ``n_calls`` calls of ``call()``, in microseconds."""
    call()  # warm-up (first-call allocations, TorchScript profiling)
    means = []
    for _ in range(n_repeats):
        start = time.perf_counter()
        for _ in range(n_calls):
            call()
        means.append((time.perf_counter() - start) / n_calls)
    return float(np.median(means) * 1e6)


def actor_latency(policy_dir: Path) -> dict:
    """Single-observation inference times of the NumPy and TorchScript actors in ``policy_dir``."""
    import torch as th

    th.set_num_threads(1)
    actor = load_controller(policy_dir / "actor_numpy.npz")
    obs = np.random.default_rng(0).standard_normal((1, len(actor.observation_names)))
    scripted = th.jit.load(str(policy_dir / "actor.pt"))
    obs_tensor = th.as_tensor(obs)

    def torchscript_call():
        with th.no_grad():
            return scripted(obs_tensor)

    return {"numpy_us": median_call_time_us(lambda: actor(obs)),
            "torchscript_us": median_call_time_us(torchscript_call, n_calls=500)}


def run(cfg) -> dict:
    """Time every exported actor; returns ``{set: {numpy_us, torchscript_us}}`` (also in the timings file)."""
    results: dict = {}
    with Stage("policy_latency", timings_dir=REPO_ROOT / cfg.paths.metrics / "timings") as stage:
        for name in cfg.train.actuator_sets:
            directory = REPO_ROOT / cfg.paths.policies / name
            if (directory / "actor_numpy.npz").exists():
                results[name] = actor_latency(directory)
        stage.record(**results)
    return results


def main() -> None:
    print(stage_main("policy_latency", lambda: run(load_params())))


if __name__ == "__main__":
    main()
