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

A measured training also reports ``checkpoint_wall_s``/``checkpoint_cpu_s`` (the checkpoints' verification
inside it), ``measured_learning_wall_s``/``measured_learning_cpu_s`` (the training without them) and the linear-
plant WRBM reduction at the reference frequency (:func:`pipeline.control.evaluation.training_metrics`, as the
train stage evaluates) of the final actor (``final_reduction_pct``) and of the selected one
(``selected_reduction_pct``); the ensemble their medians over the seeds.

``--backends`` picks the learners (default ``fast,sb3,sbx``). ``sbx``: SBX's SAC (``sbx-rl``, JAX on one CPU
thread; the optional extra ``pip install -c constraints.txt -e ".[bench-sbx]"``, skipped with a message when it is
not installed), the peer of issue 24 -- same environment, networks, batch, rates, buffer, schedule and budget
(:mod:`sbx_peer`), ``--sbx-seeds`` seeds one after the other (default ``--ensemble``), no checkpoints (its
``measured_learning_*`` is its whole training; JAX's compilation is done before the timing, as the fast kernels'),
the final actor's reduction evaluated as the others'. ``speedup_vs_sbx`` = SBX's learning wall time per seed / the
fast learner's (``_cpu``: CPU time; ``speedup_per_seed_vs_sbx``: per seed of the fast ensemble).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import threadpoolctl
import torch as th

from pipeline.config import compose_config, training_settings
from pipeline.control.env import GLAVecEnv, staggered_offsets, training_plant
from pipeline.control.evaluation import training_metrics
from pipeline.control.export import task_actor
from pipeline.control.fast_sac import LoopSchedule, ReplayBuffer, SACEnsemble, train_ensemble
from pipeline.control.simulator import BatchedGLASimulator
from pipeline.control.task import task_for
from pipeline.control.train import identified_actuators_path, load_check_models
from pipeline.control.training import _TrainingSetup, build_agent, schedule_from_config, train_policies
from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import load_ase_model
from pipeline.model.responses import reference_frequency
from pipeline.model.toy import toy_ase_model

BACKENDS = ("fast", "sb3", "sbx")
SBX_MISSING = ("sbx: skipped, sbx-rl is not installed (the optional extra: "
               "pip install -c constraints.txt -e \".[bench-sbx]\")")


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


SBX_MODULES = {"sbx", "jax", "jaxlib", "flax", "optax", "tensorflow_probability"}


def sbx_available() -> bool:
    """Whether the optional extra is installed: imports :mod:`sbx_peer` (which sets JAX's thread flags before
    jax is imported), False when one of SBX's modules is missing."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    try:
        import sbx_peer  # noqa: F401
    except ModuleNotFoundError as exc:
        if exc.name is not None and exc.name.split(".")[0] in SBX_MODULES:
            return False
        raise
    return True


def reduction_pct(cfg, model, actor) -> float:
    """The linear-plant WRBM reduction [%] at the reference frequency (one generator) of ``actor`` on ``model``,
    as the train stage evaluates a trained policy (:func:`training_metrics`)."""
    gust = cfg.gust
    ref = reference_frequency(model, gust.reference_frequency_hz, gust.reference_frequency_resolution_hz)
    return round(float(training_metrics(model, actor, gust, ref)[0][keys.wrbm_reduction(ref)]), 2)


def final_actor(run):
    """The deterministic actor at the end of the training (the last checkpoint's weights: the policy selection
    may have loaded an earlier checkpoint's into ``run.model``)."""
    last = run.checkpoints[-1]
    assert last["env_steps"] == run.env_steps, "the last checkpoint is not at the end of the training"
    selected = copy.deepcopy(run.model.actor.state_dict())    # (the SB3 actor itself does not deepcopy)
    run.model.actor.load_state_dict(last["actor_state"])
    actor = task_actor(run.model, run.task)                    # a copy of the weights
    run.model.actor.load_state_dict(selected)
    return actor


def measured_training(cfg, models, check_models, identified, seeds) -> dict:
    """One complete default training of ``seeds`` (flap4): wall and CPU seconds, of them the checkpoints', and
    the linear-plant reductions of the final and the selected actors (medians over the seeds)."""
    cpu = time.process_time()
    runs = train_policies(training_settings(cfg), models, "flap4", seeds, check_models=check_models,
                          identified_path=identified, stream=open(os.devnull, "w"), report_no_pass=False)
    cpu = time.process_time() - cpu
    wall = runs[0].train_wall_s
    ck_wall, ck_cpu = sum(r.checkpoint_wall_s for r in runs), sum(r.checkpoint_cpu_s for r in runs)
    final = [reduction_pct(cfg, models[0], final_actor(r)) for r in runs]
    selected = [reduction_pct(cfg, models[0], task_actor(r.model, r.task)) for r in runs]
    out = {"measured_train_wall_s": round(wall, 1), "measured_train_cpu_s": round(cpu, 1),
           "checkpoint_wall_s": round(ck_wall, 1), "checkpoint_cpu_s": round(ck_cpu, 1),
           "measured_learning_wall_s": round(wall - ck_wall, 1), "measured_learning_cpu_s": round(cpu - ck_cpu, 1),
           "gradient_updates": runs[0].gradient_updates, "env_steps": runs[0].env_steps,
           "final_reduction_pct": round(statistics.median(final), 2),
           "selected_reduction_pct": round(statistics.median(selected), 2)}
    if len(seeds) > 1:
        out.update(final_reduction_pct_per_seed=final, selected_reduction_pct_per_seed=selected)
    return out


def sbx_rates(cfg, plant, task, schedule, batched_steps: int, updates: int) -> tuple[float, float]:
    """As :func:`sb3_rates`; the updates as the training runs them (``gradient_steps`` per ``train`` call, one
    call before the timing compiles it)."""
    import sbx_peer

    agent = sbx_peer.build_sbx_agent(cfg.train, GLAVecEnv([plant], task, schedule.n_envs), schedule, seed=0)
    agent.learning_starts, agent.gradient_steps = 0, 0
    n = batched_steps * schedule.n_envs
    agent.learn(total_timesteps=schedule.n_envs)     # compiles the action sampling
    start = time.perf_counter()
    agent.learn(total_timesteps=n, reset_num_timesteps=False)
    collect = n / (time.perf_counter() - start)
    agent.train(gradient_steps=schedule.gradient_steps, batch_size=agent.batch_size)
    calls = max(1, updates // schedule.gradient_steps)
    start = time.perf_counter()
    for _ in range(calls):
        agent.train(gradient_steps=schedule.gradient_steps, batch_size=agent.batch_size)
    return collect, calls * schedule.gradient_steps / (time.perf_counter() - start)


def sbx_training(cfg, models, check_models, identified, seeds) -> dict:
    """SBX trainings of ``seeds`` one after the other on the environment of the SB3 path
    (:meth:`_TrainingSetup.vec_env`), budget ``train.sac.episodes``: wall and CPU seconds per seed (medians) and
    the final actors' linear-plant reductions. A short training first compiles JAX's functions."""
    import sbx_peer

    setup = _TrainingSetup.prepare(training_settings(cfg), models, "flap4", check_models, identified)
    total = setup.schedule.total_env_steps(setup.task.n_steps)
    warm = sbx_peer.build_sbx_agent(setup.train, setup.vec_env(0), setup.schedule, seed=0)
    warm.learn(total_timesteps=int(warm.learning_starts) + 10 * setup.schedule.n_envs * setup.schedule.train_freq_steps)
    walls, cpus, final, updates = [], [], [], 0
    for seed in seeds:
        agent = sbx_peer.build_sbx_agent(setup.train, setup.vec_env(seed), setup.schedule, seed)
        start, cpu = time.perf_counter(), time.process_time()
        agent.learn(total_timesteps=total, log_interval=None)
        walls.append(time.perf_counter() - start), cpus.append(time.process_time() - cpu)
        updates = int(agent._n_updates)
        final.append(reduction_pct(cfg, models[0], sbx_peer.numpy_actor_from_sbx(agent, setup.task)))
    out = {"seeds": len(seeds), "measured_learning_wall_s": round(statistics.median(walls), 1),
           "measured_learning_cpu_s": round(statistics.median(cpus), 1), "gradient_updates": updates,
           "env_steps": int(agent.num_timesteps), "final_reduction_pct": round(statistics.median(final), 2),
           "unmatched_settings": sbx_peer.unmatched_settings(setup.train), "versions": sbx_peer.versions()}
    if len(seeds) > 1:
        out.update(measured_learning_wall_s_per_seed=[round(w, 1) for w in walls],
                   measured_learning_cpu_s_per_seed=[round(c, 1) for c in cpus], final_reduction_pct_per_seed=final)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=Path("data/models/ase_30ms.nc"))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batched-steps", type=int, default=1000)
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--ensemble", type=int, default=5, help="seeds of the ensemble measurement (0: none)")
    parser.add_argument("--backends", default=",".join(BACKENDS),
                        help=f"comma-separated learners out of {','.join(BACKENDS)} (sbx: the optional extra)")
    parser.add_argument("--sbx-seeds", type=int, default=None, help="SBX trainings measured (default: --ensemble)")
    parser.add_argument("--no-measure", action="store_true", help="skip the complete trainings (rates only)")
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it)")
    args = parser.parse_args()
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    unknown = sorted(set(backends) - set(BACKENDS))
    if unknown or not backends:
        parser.error(f"--backends: expected some of {','.join(BACKENDS)}, found {args.backends!r}")
    if args.smoke:
        args.repeats, args.batched_steps, args.updates, args.ensemble, args.no_measure = 1, 20, 5, 2, True
    skipped = {}
    if "sbx" in backends and not sbx_available():
        print(SBX_MISSING, file=sys.stderr)
        backends.remove("sbx")
        skipped["sbx"] = SBX_MISSING
    th.set_num_threads(1)
    threadpoolctl.threadpool_limits(1)
    load_start = os.getloadavg()
    model = load_ase_model(args.model) if args.model.exists() else toy_ase_model()
    configs = {b: compose_config([f"train.backend={'sb3' if b == 'sbx' else b}"]) for b in BACKENDS}
    task = task_for(training_settings(configs["sb3"]), model.dt, "flap4")
    schedule = schedule_from_config(configs["sb3"].train)
    plant = training_plant(model, task)
    total = schedule.total_env_steps(task.n_steps)
    n_updates = schedule.expected_updates(task.n_steps, int(configs["sb3"].train.sac.learning_starts))
    if "fast" in backends:   # compile the fast kernels before timing (cached on disk after the first run)
        fast_rates(configs["fast"], plant, task, schedule, 10, 2, 1)

    result = {"model": str(args.model) if args.model.exists() else "toy", "actuator_set": "flap4",
              "n_envs": schedule.n_envs, "default_env_steps": total, "default_gradient_updates": n_updates,
              "backends": backends, **({"skipped": skipped} if skipped else {})}
    measure_rates = {"sb3": lambda: sb3_rates(configs["sb3"], plant, task, schedule, args.batched_steps, args.updates),
                     "fast": lambda: fast_rates(configs["fast"], plant, task, schedule, args.batched_steps,
                                                args.updates, 1),
                     "sbx": lambda: sbx_rates(configs["sbx"], plant, task, schedule, args.batched_steps, args.updates)}
    for backend in backends:
        rates = [measure_rates[backend]() for _ in range(args.repeats)]
        collect, update = (statistics.median(r[i] for r in rates) for i in (0, 1))
        result[backend] = {"collect_env_steps_per_s": round(collect), "updates_per_s": round(update, 1),
                           "predicted_train_wall_s": round(total / collect + n_updates / update, 1)}
    K = args.ensemble if "fast" in backends else 0
    if K > 1:
        rates = [fast_rates(configs["fast"], plant, task, schedule, args.batched_steps, args.updates, K)
                 for _ in range(args.repeats)]
        collect, update = (statistics.median(r[i] for r in rates) for i in (0, 1))
        result["fast_ensemble"] = {"seeds": K, "collect_env_steps_per_s": round(collect),
                                   "agent_updates_per_s": round(update, 1),
                                   "predicted_train_wall_s_per_seed": round(total / collect + n_updates / update, 1)}
    if not args.no_measure:
        check = load_check_models(configs["sb3"], [model]) if args.model.exists() else [model]
        robust = configs["sb3"].train.robust
        # the training models as the train stage loads them: the nominal one, with airspeed randomisation the
        # others of train.robust.airspeeds_ms (pipeline.control.train.load_training_models)
        models = [model] + ([m for m in check if m is not model and float(m.airspeed) in
                             [float(v) for v in robust.airspeeds_ms]] if robust.randomise_airspeed else [])
        identified = identified_actuators_path(configs["sb3"])
        result["training_airspeeds_ms"] = [float(m.airspeed) for m in models]
        for backend in ("sb3", "fast"):
            if backend in backends:
                result[backend].update(measured_training(configs[backend], models, check, identified, [0]))
        if K > 1:
            ens = measured_training(configs["fast"], models, check, identified, list(range(K)))
            ens.update(measured_train_wall_s_per_seed=round(ens["measured_train_wall_s"] / K, 1),
                       measured_train_cpu_s_per_seed=round(ens["measured_train_cpu_s"] / K, 1),
                       measured_learning_wall_s_per_seed=round(ens["measured_learning_wall_s"] / K, 1),
                       measured_learning_cpu_s_per_seed=round(ens["measured_learning_cpu_s"] / K, 1))
            result["fast_ensemble"].update(ens)
        if "sbx" in backends:
            seeds = list(range(args.sbx_seeds if args.sbx_seeds is not None else max(K, 1)))
            result["sbx"].update(sbx_training(configs["sbx"], models, check, identified, seeds))
    key = "predicted_train_wall_s" if args.no_measure else "measured_train_wall_s"
    if "sb3" in backends and "fast" in backends:
        result["speedup_vs_sb3"] = round(result["sb3"][key] / result["fast"][key], 2)
        result["speedup_vs_sb3_predicted"] = round(result["sb3"]["predicted_train_wall_s"]
                                                   / result["fast"]["predicted_train_wall_s"], 2)
        if not args.no_measure:
            result["speedup_vs_sb3_cpu"] = round(result["sb3"]["measured_train_cpu_s"]
                                                 / result["fast"]["measured_train_cpu_s"], 2)
            if K > 1:
                result["speedup_per_seed_vs_sb3"] = round(result["sb3"]["measured_train_wall_s"]
                                                          / result["fast_ensemble"]["measured_train_wall_s_per_seed"], 2)
    if "sbx" in backends and "fast" in backends:
        result["speedup_vs_sbx_predicted"] = round(result["sbx"]["predicted_train_wall_s"]
                                                   / result["fast"]["predicted_train_wall_s"], 2)
        if not args.no_measure:
            sbx_, fast = result["sbx"], result["fast"]
            result["speedup_vs_sbx"] = round(sbx_["measured_learning_wall_s"] / fast["measured_learning_wall_s"], 2)
            result["speedup_vs_sbx_cpu"] = round(sbx_["measured_learning_cpu_s"] / fast["measured_learning_cpu_s"], 2)
            if K > 1:
                ens = result["fast_ensemble"]
                result["speedup_per_seed_vs_sbx"] = round(sbx_["measured_learning_wall_s"]
                                                          / ens["measured_learning_wall_s_per_seed"], 2)
                result["speedup_per_seed_vs_sbx_cpu"] = round(sbx_["measured_learning_cpu_s"]
                                                              / ens["measured_learning_cpu_s_per_seed"], 2)
    result["load_average"] = {"start": [round(v, 2) for v in load_start],
                              "end": [round(v, 2) for v in os.getloadavg()]}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
