"""Speed of the verification closed loop: one 55 s chirp with a policy-sized actor in the loop.

Prints JSON with medians over repeats: wall time per simulation, real-time factor (simulated seconds per wall
second) for one run and aggregated over a batch, with the linear plant and with the full nonlinear plant
(actuator dead time, lag, rate/position limits, backlash; accelerometer delay and noise), for both engines of
``closed_loop.simulate`` (``numpy`` and ``compiled``). The compiled engine's one-off costs are reported apart:
``compiled_first_call_s`` (first call in this process: numba import and loading the on-disk cache, or compiling
when there is no cache) and ``compiled_cold_compile_s`` (first call in a fresh process with an empty numba cache
directory, i.e. the full compilation; skipped with ``--no-cold-compile``).

Usage: ``python benchmarks/bench_verify.py [--model data/models/ase_30ms.nc] [--repeats 3] [--batch 16]
[--engines numpy compiled] [--smoke]`` (without ``--model`` the toy model is used; the real ~235-state model is the one that
counts).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def random_actor(n_obs: int, dt: float):
    """A SAC-shaped deterministic actor (64-32 trunk, 16 mean branch) with random weights."""
    from pipeline.sim.controllers import SACNumpyActor

    rng = np.random.default_rng(0)
    sizes = [n_obs, 64, 32, 16, 1]
    layers = [(rng.normal(0, 1 / np.sqrt(a), (a, b)), np.zeros(b)) for a, b in zip(sizes[:-1], sizes[1:])]
    scale = np.array([50.0, 50.0, 50.0, 50.0, 0.17])
    return SACNumpyActor(layers, scale, np.deg2rad(10.0), ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4"),
                         ("flap4_cmd",), dt)


def chirp(dt: float, n_runs: int, duration_s: float = 55.0) -> np.ndarray:
    """The 55 s verification chirp (0.1 -> 25 Hz over 50 s, 1 deg), cut to ``duration_s`` [s]."""
    t = np.arange(int(round(min(duration_s, 55.0) / dt)) + 1) * dt
    phase = 2 * np.pi * (0.1 * t + 0.5 * (25.0 - 0.1) / 50.0 * t**2)
    w = np.where(t <= 50.0, np.deg2rad(1.0) * np.sin(phase), 0.0)
    return np.tile(w, (n_runs, 1))


def time_it(fn, repeats: int) -> tuple[float, float]:
    """Median wall time and median CPU time of this process [s]; on a shared machine the CPU time is the
    steadier of the two (another job on the same cores stretches the wall time, not the CPU time)."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return float(np.median(wall)), float(np.median(cpu))


def first_call_seconds(model_arg: str | None) -> float:
    """Wall time of the first compiled simulation in this process (1 s record, nonlinear plant)."""
    from pipeline.sim.engine import simulate

    model, params, cfg, actor = _setup(model_arg)
    gust = chirp(model.dt, 1)[:, :1000]
    start = time.perf_counter()
    simulate(model, actor, gust, outputs=("Mx",), actuators=_banks(model, params, cfg, 1)[0], engine="compiled")
    return time.perf_counter() - start


def cold_compile_seconds(model_arg: str | None) -> float:
    """:func:`first_call_seconds` in a fresh process whose numba cache directory is empty: the full compilation."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        code = ("import sys; sys.path.insert(0, 'benchmarks'); import bench_verify; "
                f"print(bench_verify.first_call_seconds({model_arg!r}))")
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def _setup(model_arg: str | None):
    from pipeline.sim.actuators import ActuatorParams
    from pipeline.config import load_params
    from pipeline.io.ase_model import load_ase_model
    from pipeline.model.toy import toy_ase_model

    model = load_ase_model(model_arg) if model_arg else toy_ase_model()
    cfg = load_params()
    return model, ActuatorParams.from_config(cfg.actuators), cfg, random_actor(5, model.dt)


def _banks(model, params, cfg, n_runs: int):
    from pipeline.sim.actuators import ActuatorBank
    from pipeline.sim.sensors import SensorBank

    return (ActuatorBank(params, model.dt, n_runs, 4),
            SensorBank(cfg.actuators.sensor_delay_s, cfg.actuators.sensor_noise_ms2, model.dt, n_runs, 4, rng=0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--engines", nargs="+", default=["numpy", "compiled"], choices=["numpy", "compiled"])
    parser.add_argument("--no-cold-compile", action="store_true", help="skip the fresh-process compile timing")
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it): 1 s of the chirp")
    args = parser.parse_args()
    if args.smoke:
        args.repeats, args.batch, args.no_cold_compile = 1, 2, True

    from pipeline.sim.engine import simulate

    model, params, cfg, actor = _setup(args.model)
    simulated_s = 1.0 if args.smoke else 55.0
    report = {"model": args.model or "toy", "n_states": model.n_states, "simulated_s": simulated_s,
              "repeats": args.repeats, "batch": args.batch, "cpu_count": os.cpu_count(),
              "load_average_1min": os.getloadavg()[0]}
    if "compiled" in args.engines:
        if not args.no_cold_compile:
            report["compiled_cold_compile_s"] = cold_compile_seconds(args.model)
        report["compiled_first_call_s"] = first_call_seconds(args.model)
    for engine in args.engines:
        for n_runs in (1, args.batch):
            gust = chirp(model.dt, n_runs, simulated_s)

            def linear():
                simulate(model, actor, gust, outputs=("Mx", "acc_5a", "flap4"), engine=engine)

            def nonlinear():
                bank, sensors = _banks(model, params, cfg, n_runs)
                simulate(model, actor, gust, outputs=("Mx", "acc_5a", "flap4"), actuators=bank, sensors=sensors,
                         engine=engine)

            for name, fn in (("linear", linear), ("nonlinear", nonlinear)):
                wall, cpu = time_it(fn, args.repeats)
                key = f"{engine}_{name}_runs{n_runs}"
                report[f"{key}_wall_s"] = wall
                report[f"{key}_cpu_s"] = cpu
                report[f"{key}_realtime_factor"] = n_runs * simulated_s / wall
                report[f"{key}_realtime_factor_cpu"] = n_runs * simulated_s / cpu
                report[f"{key}_us_per_step"] = wall / gust.shape[1] * 1e6
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
