"""Stage ``policy_latency``: time one single-observation inference of each exported actor form.

Usage: ``python -m pipeline.control.latency`` -> ``<paths.metrics>/timings/policy_latency.json`` with, per
actuator set of ``train.actuator_sets`` that has a trained policy, the median time [us] of one call (physical observation
in, rad out) of the NumPy controller (``numpy_us``), of the ONNX file under onnxruntime with one thread
(``onnxruntime_us``; Python call overhead included) and of the C export's ``step`` function timed in a C
program built with the system compiler at ``-O2`` (``c_us``; left out where no C compiler is found);
``stage_wall_s``. Latencies change from run to run and machine to machine, so they are timings (written by the
stage runner, :class:`~pipeline.io.stage.Stage`), not DVC metrics.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, load_params
from pipeline.control.deploy import c_export_name
from pipeline.sim.controllers import load_controller
from pipeline.io.stage import Stage, stage_main


def median_call_time_us(call, n_calls: int = 2000, n_repeats: int = 7) -> float:
    """Median over ``n_repeats`` of the mean time of ``n_calls`` calls of ``call()``, in microseconds."""
    call()  # warm-up (first-call allocations)
    means = []
    for _ in range(n_repeats):
        start = time.perf_counter()
        for _ in range(n_calls):
            call()
        means.append((time.perf_counter() - start) / n_calls)
    return float(np.median(means) * 1e6)


_BENCH_C = r"""
#define _POSIX_C_SOURCE 199309L
#include "{name}.h"
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

int main(int argc, char **argv)
{{
    long n = argc > 1 ? atol(argv[1]) : 100000, k;
    int r, i;
    double obs[{upper}_N_OBSERVATIONS], cmd[{upper}_N_COMMANDS];
    volatile double sink = 0.0;
    for (i = 0; i < {upper}_N_OBSERVATIONS; ++i) obs[i] = 0.1 * (i + 1);
    for (r = 0; r < 7; ++r) {{
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0; k < n; ++k) {{
            obs[0] += 1e-12;              /* a new input every call */
            {name}_step(obs, cmd);
            sink += cmd[0];
        }}
        clock_gettime(CLOCK_MONOTONIC, &t1);
        printf("%.6f\n", ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / n / 1e3);
    }}
    return sink == 12345.678;
}}
"""


def c_compiler() -> str | None:
    """The system C compiler (``$CC``, ``cc`` or ``gcc``), or ``None``."""
    import os
    import shutil

    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def c_step_time_us(c_dir: Path, name: str, n_calls: int = 20_000) -> float | None:
    """Median over 7 repeats of the mean time [us] of one ``<name>_step`` call, timed inside a C program built
    with the system compiler (``-O2``) from the exported sources in ``c_dir``; ``None`` without a compiler."""
    import subprocess
    import tempfile

    compiler = c_compiler()
    if compiler is None or not (c_dir / f"{name}.c").exists():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        bench = Path(tmp) / "bench.c"
        bench.write_text(_BENCH_C.format(name=name, upper=name.upper()))
        exe = Path(tmp) / "bench"
        subprocess.run([compiler, "-std=c99", "-O2", "-I", str(c_dir), "-o", str(exe), str(bench),
                        str(c_dir / f"{name}.c"), "-lm"], check=True, capture_output=True)
        out = subprocess.run([str(exe), str(n_calls)], capture_output=True, text=True, check=False).stdout
    return float(np.median([float(x) for x in out.split()]))


def actor_latency(policy_dir: Path, c_name: str | None = None) -> dict:
    """Single-observation inference times [us] of the exported forms in ``policy_dir``: the NumPy controller,
    the ONNX file under onnxruntime (one thread) and the C export (``c/<c_name>.c``; left out without a C
    compiler)."""
    import onnxruntime

    actor = load_controller(policy_dir / "actor_numpy.npz")
    obs = np.random.default_rng(0).standard_normal((1, len(actor.observation_names)))
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    session = onnxruntime.InferenceSession(str(policy_dir / "actor.onnx"), sess_options=options,
                                           providers=["CPUExecutionProvider"])
    feed = {session.get_inputs()[0].name: obs}
    actor.reset(1)
    for state in session.get_inputs()[1:]:   # a dynamic actor's states: command register, filter (deploy.py)
        feed[state.name] = np.zeros((1, int(state.shape[1])))
    result = {"numpy_us": median_call_time_us(lambda: actor(obs)),
              "onnxruntime_us": median_call_time_us(lambda: session.run(None, feed))}
    c_us = c_step_time_us(policy_dir / "c", c_name) if c_name else None
    if c_us is not None:
        result["c_us"] = c_us
    return result


def run(cfg) -> dict:
    """Time every exported actor; returns ``{set: {numpy_us, onnxruntime_us, c_us}}`` (also in the timings file)."""
    results: dict = {}
    with Stage("policy_latency", timings_dir=REPO_ROOT / cfg.paths.metrics / "timings") as stage:
        for name in cfg.train.actuator_sets:
            directory = REPO_ROOT / cfg.paths.policies / name
            if (directory / "actor_numpy.npz").exists():
                results[name] = actor_latency(directory, c_export_name(name))
        stage.record(**results)
    return results


def main() -> None:
    stage_main("policy_latency", lambda: run(load_params()))     # the latencies: metrics/timings/policy_latency.json


if __name__ == "__main__":
    main()
