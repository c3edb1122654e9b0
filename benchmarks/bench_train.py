"""Training throughput: SB3's SAC (``train.backend: sb3``) and the fast learner (``fast``) side by side, one run.

    python benchmarks/bench_train.py [--model data/models/ase_30ms.nc] [--repeats 3] [--ensemble 5] [--no-measure]
    python benchmarks/bench_train.py --smoke      (seconds: both learners, a few steps and updates, no training)

For the default flap4 configuration (``train.schedule``: ``n_envs`` copies, one update per ``train_freq_steps``
batched steps), per backend, medians over ``--repeats``:

- ``collect_env_steps_per_s``: collection only -- the policy acting (stochastic), environment, replay buffer --
  without learning;
- ``updates_per_s``: SAC gradient updates (batch ``train.sac.batch_size``) from the filled buffer, sampling
  included;
- ``predicted_train_wall_s``: what the default schedule costs from these two (checkpoints not included);
- ``measured_train_wall_s`` / ``measured_train_cpu_s``: one complete default training
  (:func:`pipeline.control.training.train_policies`, checkpoints and policy selection included), wall-clock and
  CPU time of this process (the CPU time is the robust number on a shared machine).

``speedup_vs_sb3`` = SB3's measured train wall time / the fast one's (predicted ones with ``--no-measure``).
``fast_ensemble``: ``--ensemble`` K seeds trained as one ensemble -- aggregate rates (agent updates/s), time per
seed. ``load_average`` before and after says how quiet the machine was. Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np
import threadpoolctl
import torch as th

from pipeline.config import compose_config, training_settings
from pipeline.control.env import GLAVecEnv, staggered_offsets, training_plant
from pipeline.control.fast_sac import LoopSchedule, ReplayBuffer, SACEnsemble, train_ensemble
from pipeline.control.simulator import BatchedGLASimulator
from pipeline.control.task import task_for
from pipeline.control.train import load_check_models
from pipeline.control.training import build_agent, schedule_from_config, train_policies
from pipeline.io.ase_model import load_ase_model
from pipeline.model.toy import toy_ase_model


def sb3_rates(cfg, plant, task, schedule, batched_steps: int, updates: int) -> tuple[float, float]:
    env = GLAVecEnv([plant], task, schedule.n_envs)
    agent = build_agent(cfg.train, env, schedule, seed=0)
    agent.learning_starts, agent.gradient_steps = 0, 0          # the policy acts, nothing learns
    n = batched_steps * schedule.n_envs
    start = time.perf_counter()
    agent.learn(total_timesteps=n)
    collect = n / (time.perf_counter() - start)
    start = time.perf_counter()
    agent.train(gradient_steps=updates, batch_size=agent.batch_size)
    return collect, updates / (time.perf_counter() - start)


def fast_rates(cfg, plant, task, schedule, batched_steps: int, updates: int, K: int) -> tuple[float, float]:
    """Aggregate env steps/s and agent updates/s of K agents as one ensemble."""
    N = schedule.n_envs
    agents = [build_agent(cfg.train, GLAVecEnv([plant], task, N), schedule, seed=s) for s in range(K)]
    learner = SACEnsemble.from_sb3(agents)
    env = BatchedGLASimulator([plant], task, K * N, start_offsets=np.tile(staggered_offsets(N, task.n_steps), K))
    loop = LoopSchedule(total_steps=batched_steps * N, n_copies=N, train_freq=1, gradient_steps=0,
                        learning_starts=0, buffer_size=batched_steps * N)
    rngs = [np.random.default_rng(s) for s in range(K)]
    buffer = ReplayBuffer(K, loop.buffer_size, N, learner.n_obs, learner.n_actions)
    start = time.perf_counter()
    train_ensemble(learner, env, loop, rngs, buffer=buffer)
    collect = K * batched_steps * N / (time.perf_counter() - start)
    B, n_a, n_o = learner.settings.batch_size, learner.n_actions, learner.n_obs
    index, noise = np.empty((K, B), dtype=np.int64), np.empty((K, 2, B, n_a), dtype=np.float32)
    # the smoothness terms (on in the default config) draw an observation perturbation per update
    perturbation = np.empty((K, B, n_o), dtype=np.float32) if learner.settings.smoothness.active else None
    start = time.perf_counter()
    for g in range(updates):   # as in train_ensemble's learning step
        for k, rng in enumerate(rngs):
            index[k] = rng.integers(0, buffer.size, size=B)
            rng.standard_normal(dtype=np.float32, out=noise[k])
            if perturbation is not None:
                rng.standard_normal(dtype=np.float32, out=perturbation[k])
        learner.update(buffer.data, index, noise, g, perturbation)
    return collect, K * updates / (time.perf_counter() - start)


def measured_training(cfg, models, check_models, seeds) -> tuple[float, float]:
    """Wall and CPU seconds of one complete default training of ``seeds`` (flap4)."""
    cpu = time.process_time()
    runs = train_policies(training_settings(cfg), models, "flap4", seeds, check_models=check_models, stream=open(os.devnull, "w"))
    return runs[0].train_wall_s, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=Path("data/models/ase_30ms.nc"))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batched-steps", type=int, default=1000)
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--ensemble", type=int, default=5, help="seeds of the ensemble measurement (0: none)")
    parser.add_argument("--no-measure", action="store_true", help="skip the complete trainings (rates only)")
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it)")
    args = parser.parse_args()
    if args.smoke:
        args.repeats, args.batched_steps, args.updates, args.ensemble, args.no_measure = 1, 20, 5, 2, True
    th.set_num_threads(1)
    threadpoolctl.threadpool_limits(1)
    load_start = os.getloadavg()
    model = load_ase_model(args.model) if args.model.exists() else toy_ase_model()
    configs = {b: compose_config([f"train.backend={b}"]) for b in ("sb3", "fast")}
    task = task_for(training_settings(configs["sb3"]), model.dt, "flap4")
    schedule = schedule_from_config(configs["sb3"].train)
    plant = training_plant(model, task)
    total = schedule.total_env_steps(task.n_steps)
    n_updates = schedule.expected_updates(task.n_steps, int(configs["sb3"].train.sac.learning_starts))
    # compile the fast kernels before timing (cached on disk after the first run)
    fast_rates(configs["fast"], plant, task, schedule, 10, 2, 1)

    result = {"model": str(args.model) if args.model.exists() else "toy", "actuator_set": "flap4",
              "n_envs": schedule.n_envs, "default_env_steps": total, "default_gradient_updates": n_updates}
    for backend in ("sb3", "fast"):
        rates = [sb3_rates(configs[backend], plant, task, schedule, args.batched_steps, args.updates)
                 if backend == "sb3" else
                 fast_rates(configs[backend], plant, task, schedule, args.batched_steps, args.updates, 1)
                 for _ in range(args.repeats)]
        collect, update = (statistics.median(r[i] for r in rates) for i in (0, 1))
        result[backend] = {"collect_env_steps_per_s": round(collect), "updates_per_s": round(update, 1),
                           "predicted_train_wall_s": round(total / collect + n_updates / update, 1)}
    K = args.ensemble
    if K > 1:
        rates = [fast_rates(configs["fast"], plant, task, schedule, args.batched_steps, args.updates, K)
                 for _ in range(args.repeats)]
        collect, update = (statistics.median(r[i] for r in rates) for i in (0, 1))
        result["fast_ensemble"] = {"seeds": K, "collect_env_steps_per_s": round(collect),
                                   "agent_updates_per_s": round(update, 1),
                                   "predicted_train_wall_s_per_seed": round(total / collect + n_updates / update, 1)}
    if not args.no_measure:
        models = [model]
        check = load_check_models(configs["sb3"], models) if args.model.exists() else models
        for backend in ("sb3", "fast"):
            wall, cpu = measured_training(configs[backend], models, check, [0])
            result[backend].update(measured_train_wall_s=round(wall, 1), measured_train_cpu_s=round(cpu, 1))
        if K > 1:
            wall, cpu = measured_training(configs["fast"], models, check, list(range(K)))
            result["fast_ensemble"].update(measured_train_wall_s=round(wall, 1),
                                           measured_train_wall_s_per_seed=round(wall / K, 1),
                                           measured_train_cpu_s_per_seed=round(cpu / K, 1))
    key = "predicted_train_wall_s" if args.no_measure else "measured_train_wall_s"
    result["speedup_vs_sb3"] = round(result["sb3"][key] / result["fast"][key], 2)
    result["speedup_vs_sb3_predicted"] = round(result["sb3"]["predicted_train_wall_s"]
                                               / result["fast"]["predicted_train_wall_s"], 2)
    if not args.no_measure:
        result["speedup_vs_sb3_cpu"] = round(result["sb3"]["measured_train_cpu_s"]
                                             / result["fast"]["measured_train_cpu_s"], 2)
        if K > 1:
            result["speedup_per_seed_vs_sb3"] = round(result["sb3"]["measured_train_wall_s"]
                                                      / result["fast_ensemble"]["measured_train_wall_s_per_seed"], 2)
    result["load_average"] = {"start": [round(v, 2) for v in load_start],
                              "end": [round(v, 2) for v in os.getloadavg()]}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
