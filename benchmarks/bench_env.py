"""Throughput of the batched GLA training environment (medians, printed as JSON).

    python benchmarks/bench_env.py [--model data/models/ase_30ms.nc] [--repeats 5] [--steps 2000] [--smoke]

For N = 1, 64, 256 (and 1024) copies: aggregated environment steps per second of ``GLAVecEnv.step`` with
random actions (one SB3 step = N transitions), BLAS limited to one thread as in training. Falls back to the
toy model when the real one does not exist (``model`` in the output says which).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import threadpoolctl

from pipeline.config import compose_config, training_settings
from pipeline.control.env import GLAVecEnv, training_plant
from pipeline.control.task import task_for
from pipeline.io.ase_model import load_ase_model
from pipeline.model.toy import toy_ase_model


def steps_per_second(env: GLAVecEnv, n_steps: int, repeats: int) -> float:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(n_steps, env.num_envs, env.action_space.shape[0])).astype(np.float32)
    env.reset()
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for a in actions:
            env.step_async(a)
            env.step_wait()
        rates.append(n_steps * env.num_envs / (time.perf_counter() - start))
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=Path("data/models/ase_30ms.nc"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--actuator-set", default="flap4")
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it)")
    args = parser.parse_args()
    if args.smoke:
        args.repeats, args.steps = 1, 20
    threadpoolctl.threadpool_limits(1)
    model = load_ase_model(args.model) if args.model.exists() else toy_ase_model()
    task = task_for(training_settings(compose_config()), model.dt, args.actuator_set)
    plant = training_plant(model, task)
    result = {"model": str(args.model) if args.model.exists() else "toy", "n_states": model.n_states,
              "n_modes_stepped": plant.n_modes, "actuator_set": args.actuator_set}
    for n in (1, 64) if args.smoke else (1, 64, 256, 1024):
        result[f"steps_per_s_n{n}"] = round(steps_per_second(GLAVecEnv([plant], task, n), args.steps, args.repeats))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
