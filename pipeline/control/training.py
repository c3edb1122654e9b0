"""SAC training of a GLA policy: agent construction, the update schedule, and per-episode monitoring.

The work per policy is fixed by ``train.sac.episodes`` episodes of ``train.episode_s`` seconds
(``episodes * n_steps`` environment transitions). ``train.schedule`` decides how they are produced and how often
the networks learn: ``n_envs`` copies are stepped together, and every ``train_freq_steps`` batched steps SB3
runs ``gradient_steps`` updates of batch ``train.sac.batch_size``. Gradient updates dominate the cost
(~7 ms each on one core), so the schedule, not the environment, sets the training time.
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numba
import numpy as np
import threadpoolctl
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.utils import update_learning_rate
from torch import nn

from pipeline.control.env import GLAVecEnv, staggered_offsets, training_plant
from pipeline.control.export import task_actor
from pipeline.control.fast_sac import LoopSchedule, SACEnsemble, train_ensemble
from pipeline.control.gate_queue import GateQueue
from pipeline.control.chirp_check import ChirpCheck
from pipeline.control.gates import GateEvaluator, Gates
from pipeline.progress import eta_text
from pipeline.control.gust_mix import GustMix, gust_mix_from_config
from pipeline.control.policy import GLASACPolicy
from pipeline.control.simulator import BatchedGLASimulator
from pipeline.sim.scatter import EffectScatter
from pipeline.control.smoothness import SmoothnessWeights, attach_to_sb3_actor
from pipeline.control.task import GLATask, make_task
from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import ASEModel
from pipeline.io.errors import ConfigError
from pipeline.settings import ActuatorsConfig, FlowConfig, TrainConfig, TrainingSettings, chain, group
from pipeline.settings.train import POLICY_SELECTIONS, TrainingPlantConfig
from pipeline.sim.actuators import ActuatorParams, delay_in_samples
from pipeline.sim.implementation import ImplementationPlant, build_verification_plant, identified_actuators


@dataclass(frozen=True)
class Schedule:
    n_envs: int
    train_freq_steps: int
    gradient_steps: int
    stagger_starts: bool
    episodes: int

    def total_env_steps(self, n_steps: int) -> int:
        return self.episodes * n_steps

    def expected_updates(self, n_steps: int, learning_starts: int) -> int:
        batched_steps = math.ceil(self.total_env_steps(n_steps) / self.n_envs)
        return (batched_steps - math.ceil(learning_starts / self.n_envs)) // self.train_freq_steps * self.gradient_steps


def schedule_from_config(train_cfg: TrainConfig) -> Schedule:
    """``train.schedule`` and ``train.sac.episodes`` of the typed ``train`` group (integers >= 1, checked by the
    schema) as a :class:`Schedule`."""
    train = group(train_cfg, TrainConfig, "train")
    s = train.schedule
    return Schedule(n_envs=int(s.n_envs), train_freq_steps=int(s.train_freq_steps),
                    gradient_steps=int(s.gradient_steps), stagger_starts=bool(s.stagger_starts),
                    episodes=int(train.sac.episodes))


class GLASAC(SAC):
    """SB3 SAC whose entropy coefficient (temperature) may learn at its own rate.

    Table 2 gives the actor and critic learning rates only; the temperature's rate is an agent setting of its
    own (MATLAB's SAC agent: ``EntropyWeightOptions.LearnRate``, default 3e-4), whereas SB3 drives all three
    optimisers with one rate. ``ent_coef_learning_rate=None`` keeps SB3's behaviour.
    """

    def __init__(self, *args, ent_coef_learning_rate: float | None = None, **kwargs):
        self.ent_coef_learning_rate = ent_coef_learning_rate
        super().__init__(*args, **kwargs)

    def _update_learning_rate(self, optimizers) -> None:
        optimizers = optimizers if isinstance(optimizers, list) else [optimizers]
        own_rate = self.ent_coef_learning_rate is not None and self.ent_coef_optimizer is not None
        shared = [o for o in optimizers if not (own_rate and o is self.ent_coef_optimizer)]
        super()._update_learning_rate(shared)
        if own_rate and self.ent_coef_optimizer in optimizers:
            update_learning_rate(self.ent_coef_optimizer, self.ent_coef_learning_rate)


def build_agent(train_cfg: TrainConfig, env: GLAVecEnv, schedule: Schedule, seed: int) -> GLASAC:
    """SB3 SAC with the paper's networks (Fig. 4) and Table 2 hyper-parameters from ``train.sac`` of the typed
    ``train`` group (rates in (0, 1], the initial std in (0, 5] and mean scale in (0, 1] or null, checked by the
    schema)."""
    sac = group(train_cfg, TrainConfig, "train").sac
    ent_rate = sac.ent_coef_learning_rate
    policy_kwargs = dict(net_arch=dict(pi=list(sac.actor_trunk), qf=list(sac.critic)),
                         actor_mean_hidden=list(sac.actor_mean_hidden), n_critics=int(sac.n_critics),
                         activation_fn=nn.ReLU, odd_actor=sac.odd_actor,
                         actor_initial_std=None if sac.initial_std is None else float(sac.initial_std),
                         actor_initial_mean_scale=(None if sac.initial_mean_scale is None
                                                   else float(sac.initial_mean_scale)))
    ent_coef = sac.ent_coef if isinstance(sac.ent_coef, str) else float(sac.ent_coef)
    n_step = int(sac.n_step_returns)
    task = getattr(env, "task", None)
    smoothness = SmoothnessWeights.from_config(
        sac.smoothness, None if task is None else task.observation_names + task.register_names)
    model = GLASAC(GLASACPolicy, env, learning_rate=float(sac.learning_rate), buffer_size=int(sac.buffer_size),
                   learning_starts=int(sac.learning_starts), batch_size=int(sac.batch_size), tau=float(sac.tau),
                   gamma=float(sac.gamma), train_freq=(schedule.train_freq_steps, "step"),
                   gradient_steps=schedule.gradient_steps, ent_coef=ent_coef, policy_kwargs=policy_kwargs,
                   n_steps=n_step, seed=seed, device="cpu", verbose=0,
                   ent_coef_learning_rate=None if ent_rate is None else float(ent_rate))
    attach_to_sb3_actor(model, smoothness)
    return model


def initial_value(model: SAC, n_obs: int) -> float:
    """Q0: the smaller critic's value of the episode's first observation (all zeros: wing at rest, no gust)
    under the deterministic action."""
    with th.no_grad():
        obs = th.zeros((1, n_obs))
        action = model.actor(obs, deterministic=True)
        return float(th.min(th.cat(model.critic(obs, action), dim=1)))


@dataclass
class TrainingRun:
    """What a training produced: the SB3 model, the task, the training curve and checkpoint traces.

    ``history``: one entry per episode's worth of collected transitions (``task.n_steps`` of them, over the
    agent's copies; :meth:`pipeline.control.simulator.BatchedGLASimulator.take_window`), the training curve of Fig. 5;
    ``complete_episodes``: how many copies ran a whole episode (with staggered starts each copy's first is
    partial, and a short training on many copies may have none).
    """

    model: SAC
    task: GLATask
    history: list[dict] = field(default_factory=list)
    complete_episodes: int = 0
    checkpoint_wall_s: float = 0.0                   # of train_wall_s: the checkpoints' verification (gates)
    checkpoint_cpu_s: float = 0.0                    # the same in CPU time of this process
    update_wall_s: float = 0.0                       # of train_wall_s: the fast ensemble's gradient updates (all seeds)
    gate_worker_compile_s: float = 0.0               # the gate workers' numba compilation (GateQueue.worker_compile_s)
    checkpoints: list[dict] = field(default_factory=list)
    train_wall_s: float = 0.0
    env_steps: int = 0
    gradient_updates: int = 0
    episodes: float = 0.0
    selection: dict = field(default_factory=dict)   # which policy is exported (select_policy)
    ensemble_size: int = 1                           # seeds trained together (train_wall_s is their total)


class TrainingMonitor(BaseCallback):
    """The training curve (Fig. 5), checkpoint evaluations (Fig. 6), progress lines and MLflow logging.

    The curve has one point per ``task.n_steps`` collected transitions: ``window_source() -> dict`` returns the
    window since the last point (reward sum, peak-to-peak loads; :meth:`BatchedGLASimulator.take_window` over the
    agent's copies), whose reward is scaled to one episode's ``n_steps`` transitions. Complete episodes are
    counted (``run.complete_episodes``). ``checkpoint_fn(model) -> dict`` runs ``n_checkpoints`` times, evenly over the training (incl. the end).

    Every curve handed to ``log_metrics(dict, step)`` uses one step axis, the environment steps so far:
    the training curve's points (``episode_*``), checkpoint results, and SB3's
    own losses, which are dumped from its logger ``n_loss_points`` times over the training (SB3 itself dumps
    only every few episodes: two points over a default training).

    ``refresh_model()``, if given, is called before the monitor reads the model's networks and
    ``before_dump()`` before it dumps the model's logger (the fast backend writes its current weights into the
    SB3 model and its losses into the logger then); ``label`` prefixes the progress lines.
    """

    def __init__(self, run: TrainingRun, total_steps: int, progress_every_s: float, moving_average: int,
                 checkpoint_fn: Callable | None, n_checkpoints: int, window_source: Callable[[], dict],
                 log_metrics: Callable | None = None, stream=None, n_loss_points: int = 200,
                 refresh_model: Callable | None = None, before_dump: Callable | None = None, label: str = "train"):
        super().__init__()
        self.run, self.total_steps, self.window_source = run, total_steps, window_source
        self._next_window = run.task.n_steps
        self.progress_every_s, self.moving_average = progress_every_s, moving_average
        self.checkpoint_fn, self.log_metrics, self.stream = checkpoint_fn, log_metrics, stream
        self.refresh_model, self.before_dump, self.label = refresh_model, before_dump, label
        self.checkpoint_at = [round(total_steps * (i + 1) / n_checkpoints) for i in range(n_checkpoints)] \
            if checkpoint_fn is not None and n_checkpoints > 0 else []
        self.loss_every = max(1, total_steps // max(1, n_loss_points))
        self._next_loss_dump = self.loss_every
        self._start = self._last_print = 0.0
        self._eta = None

    def _on_training_start(self) -> None:
        self._start = self._last_print = time.perf_counter()
        self._eta = None

    def _on_step(self) -> bool:
        # an event added here is an event of next_event too: the fast loop calls this only when one is due
        n_steps = self.run.task.n_steps
        self.run.complete_episodes += sum(1 for info in self.locals["infos"]
                                          if info.get("gla") is not None and info["gla"]["length"] == n_steps)
        if self.num_timesteps >= self._next_window:
            self._next_window += n_steps
            entry = self._record_window(self.window_source())
            if self.log_metrics is not None:
                self.log_metrics({f"episode_{k}": float(v) for k, v in entry.items()
                                  if k not in ("episode", "env_steps")}, step=int(self.num_timesteps))
        if self.num_timesteps >= self._next_loss_dump:
            self._next_loss_dump += self.loss_every
            if self.before_dump is not None:
                self.before_dump()
            self.logger.dump(step=int(self.num_timesteps))
        if self.checkpoint_at and self.num_timesteps >= self.checkpoint_at[0]:
            self.checkpoint_at.pop(0)
            self._checkpoint()
        now = time.perf_counter()
        if now - self._last_print >= self.progress_every_s:
            self._last_print = now
            self._print_progress(now)
        return True

    def next_event(self) -> tuple[int, float]:
        """When this monitor has something to do next: the environment step of its next curve point, loss dump
        or checkpoint, and the clock time (``time.perf_counter``) of its next progress line. Before both, a step
        without finished episodes changes nothing here (the fast loop does not call :meth:`on_step` then)."""
        return min([self._next_window, self._next_loss_dump] + self.checkpoint_at[:1]), \
            self._last_print + self.progress_every_s

    def _on_training_end(self) -> None:
        while self.checkpoint_at:  # the last checkpoint is due at the very end
            self.checkpoint_at.pop(0)
            self._checkpoint()
        self.collect_gates()
        self._print_progress(time.perf_counter())

    def collect_gates(self) -> None:
        """Wait for the gate evaluations still running elsewhere (:class:`~pipeline.control.gate_queue.GateQueue`)
        and complete their checkpoints; their gate curves go to ``log_metrics`` at their own steps."""
        start, start_cpu = time.perf_counter(), time.process_time()
        for result in self.run.checkpoints:
            added = _complete_gates(result)
            if added is not None and self.log_metrics is not None:
                self.log_metrics(added, step=int(result["env_steps"]))
        self.run.checkpoint_wall_s += time.perf_counter() - start
        self.run.checkpoint_cpu_s += time.process_time() - start_cpu

    def _refresh(self) -> None:
        if self.refresh_model is not None:
            self.refresh_model()

    def _record_window(self, window: dict) -> dict:
        self._refresh()
        history = self.run.history
        reward = window["reward"] * self.run.task.n_steps / max(window["steps"], 1)   # one episode's worth
        rewards = [h["reward"] for h in history[-(self.moving_average - 1):]] + [reward]
        entry = {"episode": len(history) + 1, "env_steps": int(self.num_timesteps), "reward": reward,
                 "reward_moving_average": float(np.mean(rewards)),
                 "q0": initial_value(self.model, self.run.task.n_observations),
                 "wrbm_p2p": window["wrbm_p2p"], "acc_5a_p2p": window["acc_5a_p2p"]}
        history.append(entry)
        return entry

    def _checkpoint(self) -> None:
        start, start_cpu = time.perf_counter(), time.process_time()
        self._refresh()
        result = self.checkpoint_fn(self.model)
        self.run.checkpoint_wall_s += time.perf_counter() - start
        self.run.checkpoint_cpu_s += time.process_time() - start_cpu
        result["env_steps"] = int(self.num_timesteps)
        self.run.checkpoints.append(result)
        pending = result.get("pending_gates")
        if pending is not None and pending.done():   # evaluated here: complete now, as without a queue
            _complete_gates(result)
        if self.log_metrics is not None:
            self.log_metrics({k: v for k, v in result.items() if np.isscalar(v)}, step=int(self.num_timesteps))

    def _print_progress(self, now: float) -> None:
        elapsed = now - self._start
        done = self.num_timesteps
        rate = done / elapsed if elapsed > 0 else 0.0
        if self._eta is None:
            from pipeline.progress import Eta

            self._eta = Eta(self.total_steps, self._start)
        eta = self._eta(done, now)
        n_steps = self.run.task.n_steps
        last = self.run.history[-1] if self.run.history else None
        reward = f" reward {last['reward']:.0f} WRBM p2p {last['wrbm_p2p']:.1f}" if last else ""
        line = (f"episodes {done / n_steps:6.1f}/{self.total_steps / n_steps:.0f}  env steps {done:,}  "
                f"{rate:,.0f} steps/s  updates {self.model._n_updates:,}  elapsed {elapsed:.0f} s  "
                f"{eta_text(eta)}{reward}")
        if self.stream is None:   # the stage's logger (stderr, or a Hydra job's log), see pipeline.progress
            from pipeline.progress import logger

            logger("train").info("%s%s", "" if self.label == "train" else f"{self.label}: ", line)
        else:
            print(f"[{self.label}] {line}", file=self.stream, flush=True)


def chirp_checkpoint(chirp: ChirpCheck, gate_queue: GateQueue | None = None) -> Callable:
    """A checkpoint function: the ``chirp`` record of the deterministic policy (training chirp, spectral radii on
    the training model and the check models) and a copy of the actor's weights (key
    ``actor_state``, for :func:`select_policy`). With a ``gate_queue`` (:func:`checkpoint_gate_queue`) also the
    actor's gate evaluation, submitted to it (``pending_gates``, a :class:`~pipeline.control.gate_queue.
    PendingGates`); :class:`TrainingMonitor` completes the record with the gate quantities (``gates``, a dict;
    flattened as ``gate_<key>`` scalars for MLflow) and the list of gates missed (``gates_missed``). A queue
    whose ``record`` is this chirp check (:func:`checkpoint_gate_queue`) computes it with the gates, wherever it
    evaluates them; the completed record has the same keys in the same order either way."""
    queued = gate_queue is not None and gate_queue.record is chirp

    def evaluate(model: SAC) -> dict:
        actor = task_actor(model, chirp.task)
        out = {} if queued else chirp(actor)
        out["actor_state"] = copy.deepcopy(model.actor.state_dict())
        if gate_queue is not None:
            out["pending_gates"] = gate_queue.submit(actor)
        return out

    return evaluate


_GATE_SCALARS = ("checkpoint_gates_missed",)
"""The checkpoint scalars that come with its gates (beside the ``gate_<key>`` quantities)."""


def _complete_gates(result: dict) -> dict | None:
    """Put a checkpoint's gate evaluation into its record (``gates``, ``gates_missed``,
    ``checkpoint_gates_missed``, ``gate_<key>``; the chirp record in front where the queue computed it); returns
    the scalars it added (for MLflow), None if it had none pending."""
    pending = result.pop("pending_gates", None)
    if pending is None:
        return None
    quantities, missed = pending.result()
    record = pending.record()
    env_steps = result.pop("env_steps", None)     # the record's keys in one order, wherever it was evaluated
    added = {}
    if record is not None:                        # chirp_checkpoint's order: the chirp record, then the rest
        rest = dict(result)
        result.clear()
        result.update(record)
        result.update(rest)
        added.update({k: v for k, v in record.items() if np.isscalar(v)})
    result["gates"], result["gates_missed"] = quantities, missed
    result["checkpoint_gates_missed"] = len(missed)
    gate_scalars = {f"gate_{k}": v for k, v in quantities.items()}
    result.update(gate_scalars)
    added.update({k: result[k] for k in _GATE_SCALARS})
    added.update(gate_scalars)
    if env_steps is not None:
        result["env_steps"] = env_steps
    return added


def checkpoint_gate_queue(settings: TrainingSettings, models: list[ASEModel], plant, gates: Gates,
                          set_name: str, workers: int = 0, record: ChirpCheck | None = None) -> GateQueue:
    """The checkpoint gates of :func:`chirp_checkpoint`: a :class:`~pipeline.control.gate_queue.GateQueue` of
    the gate quantities of an actor on the verification ``plant`` with ``models`` (all airspeeds; the nominal one
    ``flow.airspeed_ms`` of ``settings.flow`` must be among them), on the settings' ``flow``, ``gust`` and
    ``verify``, and the gates it misses (:meth:`Gates.check`), evaluated by ``workers`` worker processes while
    the training goes on (0: in the training's process, at the checkpoint), with the checkpoint's ``record``
    (a :class:`ChirpCheck`) where given."""
    by_speed = {float(m.airspeed): m for m in models}
    nominal = float(settings.flow.airspeed_ms)
    missing = [u for u in gates.airspeeds_ms + (nominal,) if u not in by_speed]
    if missing:
        raise ConfigError("train.selection.gates.airspeeds_ms", "airspeeds_ms",
                          f"airspeeds with a model (have {sorted(by_speed)})", str(missing))
    # shared by every checkpoint and seed
    evaluate = GateEvaluator(by_speed, plant, settings.flow, settings.gust, settings.verify, set_name)
    return GateQueue(evaluate, gates, workers, record)


class GatesNotPassed(RuntimeError):
    """No checkpoint of a training passed the deployment gates (``train.selection.on_no_pass: fail``)."""


def check_policy_selection(selection: str) -> str:
    """``selection`` (an argument of :func:`select_policy`) if it is one of the schema's
    :data:`~pipeline.settings.train.POLICY_SELECTIONS`, else a :class:`ConfigError` naming the key."""
    if selection not in POLICY_SELECTIONS:
        raise ConfigError("train.policy_selection", "policy_selection", f"one of {POLICY_SELECTIONS}",
                          repr(selection))
    return selection


@dataclass(frozen=True)
class SelectionSettings:
    """``train.policy_selection`` with, for ``gates``, the limits and what to do when no checkpoint passes."""

    mode: str
    gates: Gates | None = None
    on_no_pass: str = "fail"
    among_passing: str = "latest"


def selection_settings(train: TrainConfig, flow: FlowConfig) -> SelectionSettings:
    """``train.policy_selection`` and ``train.selection`` (gates, on_no_pass) of the typed ``train`` group (the
    schema checks the choices and the limits); airspeeds of the gates default to ``flow.envelope_airspeeds_ms``
    of the typed ``flow`` group."""
    if train.policy_selection != "gates":
        return SelectionSettings(str(train.policy_selection))
    gates = train.selection.gates
    if gates.airspeeds_ms is None:
        gates = replace(gates, airspeeds_ms=[float(v) for v in flow.envelope_airspeeds_ms])
    return SelectionSettings("gates", Gates.from_config(gates), str(train.selection.on_no_pass),
                             str(train.selection.among_passing))


def select_policy(run: "TrainingRun", selection: str | SelectionSettings, stream=None,
                  report_no_pass: bool = True) -> dict:
    """Choose the policy to export and load its weights into ``run.model.actor``; returns what was chosen.

    ``final``: the actor at the end of training. ``last_stable``: the latest checkpoint whose linearised closed
    loop is stable (spectral radius < 1) on every check model (the verification airspeeds); without one, the
    latest that is stable on the training model; without that, the final actor. The reward hardly sees a loop
    that is unstable only at a high-frequency mode, where the limit cycle is tiny (docs/training.md).
    ``gates``: the latest checkpoint that passes every deployment gate (checkpoints carry ``gates_missed`` from
    :func:`chirp_checkpoint`); when none does, :class:`GatesNotPassed` names the gates the checkpoints missed, or
    with ``on_no_pass: warn`` a loud warning goes to ``stream`` (default: the stage's logger, shown also under
    CI) and the checkpoint that misses the fewest gates
    (the latest of those) is exported, flagged ``selected_passes_gates: false``. ``report_no_pass=False``
    leaves that report to the caller (:func:`report_gates_not_passed`): with several seeds only the exported
    seed's selection decides. The critics and the rest of the SB3 state stay those at the end of training.
    """
    settings = selection if isinstance(selection, SelectionSettings) else SelectionSettings(
        check_policy_selection(selection))
    checkpoints = run.checkpoints
    final = {"selected_checkpoint": len(checkpoints), "n_checkpoints": len(checkpoints),
             "selected_spectral_radius": checkpoints[-1]["checkpoint_spectral_radius"] if checkpoints else None}
    if settings.mode == "gates":
        return _select_by_gates(run, settings, stream, report_no_pass)
    selection = settings.mode
    if selection == "final" or not checkpoints:
        return {**final, "policy_selection": selection}
    robust = [i for i, c in enumerate(checkpoints)
              if c.get("checkpoint_spectral_radius_max", c["checkpoint_spectral_radius"]) < 1.0]
    stable = [i for i, c in enumerate(checkpoints) if c["checkpoint_spectral_radius"] < 1.0]
    if not stable:
        return {**final, "policy_selection": selection, "selected_is_stable": False,
                "selected_is_stable_at_all_check_airspeeds": False}
    i = robust[-1] if robust else stable[-1]
    run.model.actor.load_state_dict(checkpoints[i]["actor_state"])
    return {"policy_selection": selection, "selected_checkpoint": i + 1, "n_checkpoints": len(checkpoints),
            "selected_spectral_radius": checkpoints[i]["checkpoint_spectral_radius"],
            "selected_spectral_radius_max": checkpoints[i].get("checkpoint_spectral_radius_max"),
            "selected_is_stable": True, "selected_is_stable_at_all_check_airspeeds": bool(robust),
            "selected_env_steps": checkpoints[i]["env_steps"]}


def gates_not_passed_message(selection: dict) -> str:
    """One line on a selection (:func:`select_policy`, ``gates``) whose checkpoint misses gates: which, by how much."""
    missed = selection["selected_gates_missed"]
    return (f"no checkpoint of {selection['n_checkpoints']} passes the deployment gates (train.selection.gates); "
            f"the closest, checkpoint {selection['selected_checkpoint']}, misses {len(missed)}: {'; '.join(missed)}")


def report_gates_not_passed(selection: dict, on_no_pass: str, stream=None, prefix: str = "") -> None:
    """A selection that passes no gate: ``on_no_pass: fail`` raises :class:`GatesNotPassed`, ``warn`` prints a
    loud warning to ``stream`` (default: the train stage's logger)."""
    message = prefix + gates_not_passed_message(selection)
    if on_no_pass == "fail":
        raise GatesNotPassed(message + " (train.selection.on_no_pass: warn exports it with a warning)")
    banner = "!" * 100
    text = (f"{banner}\nWARNING: {message}\nexporting checkpoint {selection['selected_checkpoint']} anyway "
            f"(train.selection.on_no_pass: warn)\n{banner}")
    if stream is None:
        from pipeline.progress import logger

        logger("train").warning("%s", text)
    else:
        print(text, file=stream, flush=True)


def _select_by_gates(run: "TrainingRun", settings: SelectionSettings, stream, report_no_pass: bool = True) -> dict:
    checkpoints = run.checkpoints
    if not checkpoints or any("gates_missed" not in c for c in checkpoints):
        raise ValueError("policy_selection 'gates' needs checkpoints evaluated with a gate function")
    base = {"policy_selection": "gates", "n_checkpoints": len(checkpoints),
            "gates_checked": settings.gates.active(),
            "checkpoint_gates_missed": [len(c["gates_missed"]) for c in checkpoints]}
    passing = [i for i, c in enumerate(checkpoints) if not c["gates_missed"]]
    if passing and settings.among_passing == "best":
        # the largest gated reduction at the reference frequency, one generator, on the verification plant
        # (the later of equal ones)
        reduction = lambda j: checkpoints[j]["gates"][keys.wrbm_reduction(  # noqa: E731
            checkpoints[j]["gates"]["reference_frequency_hz"], 1)]
        i = max(passing, key=lambda j: (reduction(j), j))
        reason = (f"largest reduction of the {len(passing)} of {len(checkpoints)} checkpoints passing all gates "
                  f"({reduction(i):.1f} %)")
    elif passing:
        i = passing[-1]
        reason = f"latest of {len(checkpoints)} checkpoints passing all gates ({len(passing)} pass)"
    else:
        fewest = min(len(c["gates_missed"]) for c in checkpoints)
        i = max(j for j, c in enumerate(checkpoints) if len(c["gates_missed"]) == fewest)
        reason = f"no checkpoint passes; fewest gates missed ({fewest}), latest of those (on_no_pass: warn)"
    c = checkpoints[i]
    chosen = {**base, "selected_checkpoint": i + 1, "selected_env_steps": c["env_steps"],
              "selected_passes_gates": bool(passing), "selected_gates_missed": list(c["gates_missed"]),
              "selection_reason": reason, "selected_spectral_radius": c["checkpoint_spectral_radius"],
              "selected_spectral_radius_max": c.get("checkpoint_spectral_radius_max"),
              **{f"selected_{k}": v for k, v in c["gates"].items()}}
    if not passing and report_no_pass:
        report_gates_not_passed(chosen, settings.on_no_pass, stream)   # raises with on_no_pass: fail
    run.model.actor.load_state_dict(c["actor_state"])
    return chosen


CHAIN_EFFECTS = {element.switch: element.param for element in chain.SIGNAL_ORDER if element.switch is not None}
"""train.plant switch -> the ActuatorParams field it keeps (off: None), from the chain's table."""


def training_implementation(plant: TrainingPlantConfig, actuators: ActuatorsConfig, task: GLATask,
                            identified_path=None) -> ImplementationPlant:
    """The implementation plant of ``train.plant`` (the typed group ``plant``) for the task's flaps, with the
    typed ``actuators`` group: the :class:`~pipeline.sim.implementation.ImplementationPlant` the training
    simulator steps (the type verification uses, here with its scatter and flap measurement delay).

    ``train.plant.actuators``: ``linear`` (the model's own actuators, the paper's training plant),
    ``identified`` (the identify stage's file ``identified_path``) or ``table1`` (``actuators``); the
    switches ``dead_time``, ``lag``, ``rate_limit``, ``position_limit``, ``backlash`` keep or drop each effect of
    the chain; ``sensor_delay`` and ``sensor_noise`` (bool) take ``actuators.sensor_delay_s`` and
    ``actuators.sensor_noise_ms2``. The schema checks the choices, the switches, the scatter and that a scatter
    has the effect it varies; what is checked here is the argument: the identified file exists (a
    :class:`~pipeline.io.errors.MissingInputError` naming it, as in verification).
    """
    source = str(plant.actuators)
    params = None
    if source != "linear":
        if source == "identified":
            params = identified_actuators(identified_path, task.flaps, "train.plant.actuators")
        else:
            params = ActuatorParams.from_config(actuators, task.flaps)
        params = params.with_values(**{field: None for switch, field in CHAIN_EFFECTS.items()
                                       if not getattr(plant, switch)})
    delay = float(actuators.sensor_delay_s) if plant.sensor_delay else 0.0
    noise = float(actuators.sensor_noise_ms2) if plant.sensor_noise else 0.0
    if plant.dead_time_at_sensors:
        # The accelerometer loop (command -> dead time -> wing -> accelerometer -> sensor delay) is a chain of
        # linear blocks, so its delays add wherever they sit: moved behind the accelerometers, the dead time
        # leaves that loop as it is while the policy sees its command act on the measured flap one sample
        # later (a delay in front of the actuator would hide every action from the observations for its
        # length, and the critic could not tell actions apart). The flap-measurement loop then has no dead
        # time: the spatial smoothness term on the flap observations (smoothness.spatial_std_flap) keeps that
        # loop's gain small, and the gates check the loop with the dead time where it is.
        samples = int(delay_in_samples(params.dead_time_s, task.dt, task.n_actions).max())
        delay = (int(delay_in_samples(delay, task.dt, 1)[0]) + samples) * task.dt
        params = params.with_values(dead_time_s=None)
        # ... unless the flap measurement is delayed by the dead time too: then every loop the policy closes
        # (accelerometers and measured flaps) has the deployed loop's delays, and the reward still answers the
        # action at once
        flap_delay = samples * task.dt if plant.dead_time_at_flap_measurement else 0.0
    else:
        flap_delay = 0.0
    scatter = EffectScatter.from_config(plant.scatter)
    # what the delay scatters need depends on the chain built here (the identified file, the model's dt)
    if scatter.dead_time_varies:
        if params is None or params.dead_time_s is None:
            raise ConfigError("train.plant.scatter.dead_time_steps", "dead_time_steps",
                              "[0, 0] unless train.plant.actuators is identified or table1 with train.plant.dead_time "
                              "true", "a dead-time scatter without the actuator dead time")
        _check_delay_floor("train.plant.scatter.dead_time_steps", "dead_time_steps", scatter.dead_time_steps[0],
                           int(delay_in_samples(params.dead_time_s, task.dt, task.n_actions).min()), task.dt)
    if scatter.sensor_delay_varies:
        if delay == 0.0:
            raise ConfigError("train.plant.scatter.sensor_delay_steps", "sensor_delay_steps",
                              "[0, 0] unless train.plant.sensor_delay is true (and actuators.sensor_delay_s > 0)",
                              "a sensor-delay scatter without the sensor delay")
        _check_delay_floor("train.plant.scatter.sensor_delay_steps", "sensor_delay_steps",
                           scatter.sensor_delay_steps[0], int(delay_in_samples(delay, task.dt, 1)[0]), task.dt)
    nonlinear = params is not None or delay > 0.0 or noise > 0.0 or flap_delay > 0.0
    return ImplementationPlant(actuators=params, sensor_delay_s=delay, sensor_noise_ms2=noise, nonlinear=nonlinear,
                               source=source, scatter=scatter, flap_measurement_delay_s=flap_delay)


def _check_delay_floor(key: str, name: str, lo: int, nominal: int, dt: float) -> None:
    """A delay scatter may not draw a negative delay: ``nominal + lo >= 0`` (samples of ``dt``)."""
    if nominal + lo < 0:
        raise ConfigError(key, name, f"lo >= -{nominal} (the nominal delay is {nominal} samples of {dt:g} s)",
                          repr(lo))


def check_backend(train_cfg: TrainConfig) -> str:
    """``train.backend`` of the typed ``train`` group (``sb3`` or ``fast``, checked by the schema)."""
    return str(group(train_cfg, TrainConfig, "train").backend)


def train_policy(settings: TrainingSettings, models: list[ASEModel], actuator_set: str | None = None,
                 log_metrics: Callable | None = None, sb3_logger=None, stream=None,
                 check_models: list[ASEModel] | None = None, identified_path=None,
                 gate_plant=None, report_no_pass: bool = True, gate_workers: int = 0) -> TrainingRun:
    """Validate the settings, then train one policy with seed ``settings.seed`` on ``models[0]`` (all of them with
    airspeed randomisation). ``settings``: the typed groups of the training
    (:class:`~pipeline.settings.root.TrainingSettings`, from :func:`pipeline.config.training_settings`).

    ``log_metrics(dict, step)`` receives the per-episode and checkpoint metrics (e.g. ``mlflow.log_metrics``);
    ``sb3_logger`` (an SB3 ``Logger``) receives SB3's own losses and entropy coefficient. ``train.backend``
    selects the learner: ``sb3`` (SB3's SAC) or ``fast`` (:mod:`pipeline.control.fast_sac`, the same SAC).
    ``check_models``: the models at the verification airspeeds (selection checks). ``gate_plant``: the
    verification plant of the gates (``train.policy_selection: gates``; default: the verify stage's plant from
    the settings, identified actuators read from ``settings.gate_identified_path``). ``gate_workers``: worker
    processes that evaluate the checkpoints' gates while the training goes on (0: in this process; the numbers
    are the same, :mod:`pipeline.control.gate_queue`).
    """
    return train_policies(settings, models, actuator_set, [int(settings.seed)], [log_metrics], [sb3_logger], stream,
                          check_models, identified_path, gate_plant, report_no_pass, gate_workers)[0]


def train_policies(settings: TrainingSettings, models: list[ASEModel], actuator_set: str | None, seeds: list[int],
                   log_metrics: list[Callable | None] | None = None, sb3_loggers: list | None = None,
                   stream=None, check_models: list[ASEModel] | None = None,
                   identified_path=None, gate_plant=None, report_no_pass: bool = True,
                   gate_workers: int = 0) -> list[TrainingRun]:
    """One policy per seed of ``seeds`` (same configuration otherwise), as :func:`train_policy`.

    With ``train.backend: fast`` the K seeds train together as one vectorised ensemble (one batched update
    for all K agents, K x ``n_envs`` environment copies stepped together), which costs much less than K
    separate trainings; with ``sb3`` they train one after the other. ``log_metrics`` and ``sb3_loggers``: one
    entry per seed (or ``None``). Each run's ``train_wall_s`` is the wall time of the whole (ensemble)
    training, ``ensemble_size`` the number of seeds trained together. ``report_no_pass``: see :func:`select_policy`;
    ``gate_workers``: see :func:`train_policy`.
    """
    seeds = [int(v) for v in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one: {seeds}")
    log_metrics = list(log_metrics) if log_metrics is not None else [None] * len(seeds)
    sb3_loggers = list(sb3_loggers) if sb3_loggers is not None else [None] * len(seeds)
    if len(log_metrics) != len(seeds) or len(sb3_loggers) != len(seeds):
        raise ValueError("log_metrics and sb3_loggers need one entry per seed")
    th.set_num_threads(1)
    # Small batched matrix products: BLAS threads only add synchronisation on a shared 2-core machine.
    blas_limit = threadpoolctl.threadpool_limits(1)
    try:
        setup = _TrainingSetup.prepare(settings, models, actuator_set, check_models, identified_path, gate_plant,
                                       gate_workers)
        with setup, _learner_threads(setup.gate_queue.workers if setup.gate_queue is not None else 0) as threads:
            if setup.backend == "fast":
                runs = _train_fast(setup, seeds, log_metrics, sb3_loggers, stream, report_no_pass, threads)
            else:
                runs = [_train_sb3(setup, seed, log, logger, stream, report_no_pass)
                        for seed, log, logger in zip(seeds, log_metrics, sb3_loggers)]
            if setup.gate_queue is not None:     # one queue for all of them: each run reports the total
                for run in runs:
                    run.gate_worker_compile_s = setup.gate_queue.worker_compile_s()
            return runs
    finally:
        blas_limit.restore_original_limits()


@dataclass(frozen=True)
class LearnerThreads:
    """numba's thread counts of the learner: ``beside`` the gate workers (the cores they leave, at least one)
    and ``alone`` (while they have nothing to do: every thread the caller allows)."""

    beside: int
    alone: int

    def for_queue(self, queue: GateQueue | None) -> Callable[[], int]:
        """``() -> threads`` for :func:`pipeline.control.fast_sac.train_ensemble`: ``alone`` while ``queue``'s
        workers wait (:meth:`GateQueue.busy`), else ``beside``."""
        if queue is None or queue.workers == 0 or self.alone == self.beside:
            return lambda: self.beside
        return lambda: self.beside if queue.busy() else self.alone


@contextlib.contextmanager
def _learner_threads(gate_workers: int):
    """numba's threads for the block (the fast ensemble's agents update in parallel threads): the cores the gate
    workers leave, at least one, and never more than the caller allows (a sweep job's one thread stays one);
    yields the :class:`LearnerThreads`, whose ``alone`` count the updates take while the workers wait. A learner
    thread on a core a gate worker uses only waits beside it: flap4 on 2 cores with one worker, 2 threads -> 1,
    stage 191.5 -> 189.1 s wall, 357 -> 266 s CPU (one run each). Taking the second core back whenever the
    worker waits (issue 24; two interleaved A/B pairs, load 1-1.8): stage 175.4 -> 170.5 and 216.1 -> 199.3 s,
    updates 103.3 -> 93.3 and 127.8 -> 109.3 s, at 24 and 15 % more CPU (OpenMP's second thread spins a while
    after each parallel region before it sleeps; OMP_WAIT_POLICY=PASSIVE was slower, 181.8 s)."""
    previous = numba.get_num_threads()
    threads = LearnerThreads(beside=max(1, min(previous, (os.cpu_count() or 1) - gate_workers)), alone=previous)
    numba.set_num_threads(threads.beside)
    try:
        yield threads
    finally:
        numba.set_num_threads(previous)


@dataclass
class _TrainingSetup:
    """Everything a training needs from the configuration, validated before anything is trained."""

    train: TrainConfig
    task: GLATask
    schedule: Schedule
    selection: SelectionSettings
    backend: str
    implementation: ImplementationPlant
    plants: list
    checkpoint_fn: Callable
    gust_mix: GustMix | None = None
    gate_queue: GateQueue | None = None

    @classmethod
    def prepare(cls, settings: TrainingSettings, models, actuator_set, check_models, identified_path,
                gate_plant=None, gate_workers: int = 0) -> "_TrainingSetup":
        train = settings.train
        task = make_task(train, settings.gust.chirp, models[0].dt, actuator_set)
        schedule = schedule_from_config(train)
        selection = selection_settings(train, settings.flow)
        backend = check_backend(train)
        chirp = ChirpCheck.on(models[0], task, check_models)
        gate_queue = None
        if selection.mode == "gates":
            if gate_plant is None:
                gate_plant = build_verification_plant(settings.verify, settings.actuators, int(settings.seed),
                                                      settings.gate_identified_path)
            gate_models = list(check_models or []) + [
                m for m in models if all(m.airspeed != c.airspeed for c in (check_models or []))]
            set_name = train.actuator_set if actuator_set is None else actuator_set
            # the chirp record goes with the gates: with a worker it costs the learner nothing
            gate_queue = checkpoint_gate_queue(settings, gate_models, gate_plant, selection.gates, set_name,
                                               gate_workers, record=chirp)
        robust = train.robust
        implementation = training_implementation(train.plant, settings.actuators, task, identified_path)
        gust_mix = gust_mix_from_config(train.gust_mix, task.dt)
        plant_models = models if robust.randomise_airspeed else models[:1]
        plants = [training_plant(m, task) for m in plant_models]
        return cls(train, task, schedule, selection, backend, implementation, plants,
                   chirp_checkpoint(chirp, gate_queue=gate_queue),
                   gust_mix if gust_mix.active else None, gate_queue)

    def __enter__(self) -> "_TrainingSetup":
        return self

    def __exit__(self, *exc) -> None:
        if self.gate_queue is not None:    # the worker process of the checkpoint gates
            self.gate_queue.close()

    def vec_env(self, seed: int) -> GLAVecEnv:
        return GLAVecEnv(self.plants, self.task, self.schedule.n_envs, stagger=self.schedule.stagger_starts,
                         implementation=self.implementation, seed=seed, gust_mix=self.gust_mix)

    def monitor(self, run: TrainingRun, log_metrics, stream, window_source: Callable[[], dict],
                **kwargs) -> "TrainingMonitor":
        t = self.train
        return TrainingMonitor(run, self.schedule.total_env_steps(self.task.n_steps), float(t.progress_every_s),
                               int(t.moving_average_episodes), self.checkpoint_fn, int(t.checkpoints),
                               window_source=window_source, log_metrics=log_metrics, stream=stream, **kwargs)


def _train_sb3(setup: _TrainingSetup, seed: int, log_metrics, sb3_logger, stream,
               report_no_pass: bool = True) -> TrainingRun:
    env = setup.vec_env(seed)
    model = build_agent(setup.train, env, setup.schedule, seed)
    if sb3_logger is not None:
        model.set_logger(sb3_logger)
    run = TrainingRun(model=model, task=setup.task)
    monitor = setup.monitor(run, log_metrics, stream, window_source=env.sim.take_window)
    start = time.perf_counter()
    # SB3's own log dumps are off (log_interval=None): the monitor dumps its logger on the env-step axis.
    model.learn(total_timesteps=setup.schedule.total_env_steps(setup.task.n_steps), callback=monitor,
                log_interval=None)
    run.train_wall_s = time.perf_counter() - start
    run.env_steps = int(model.num_timesteps)
    run.gradient_updates = int(model._n_updates)
    run.episodes = run.env_steps / setup.task.n_steps
    run.selection = select_policy(run, setup.selection, stream, report_no_pass)
    return run


def _train_fast(setup: _TrainingSetup, seeds: list[int], log_metrics, sb3_loggers, stream,
                report_no_pass: bool = True, threads: LearnerThreads | None = None) -> list[TrainingRun]:
    """The K seeds as one :class:`pipeline.control.fast_sac.SACEnsemble`. SB3 builds and initialises each
    agent (same networks, initial weights and hyper-parameters as the ``sb3`` backend for that seed) and
    receives the trained state, so export and policy selection are those of the SB3 path. ``threads``: the
    updates' numba threads beside and without the gate workers' work (default: leave numba's count)."""
    task, schedule, K, N = setup.task, setup.schedule, len(seeds), setup.schedule.n_envs
    agents = [build_agent(setup.train, setup.vec_env(seed), schedule, seed) for seed in seeds]
    for agent, logger in zip(agents, sb3_loggers):
        agent.set_logger(logger if logger is not None else Logger(folder=None, output_formats=[]))
    learner = SACEnsemble.from_sb3(agents)
    runs = [TrainingRun(model=agent, task=task) for agent in agents]
    offsets = staggered_offsets(N, task.n_steps) if schedule.stagger_starts else np.zeros(N, dtype=int)
    # The environment's own randomness (sensor noise, airspeed draws) comes from one generator for all copies:
    # the seed's own with one seed, one derived from all of them for an ensemble.
    env_seed = seeds[0] if K == 1 else int(np.random.SeedSequence(seeds).generate_state(1)[0])
    env = BatchedGLASimulator(setup.plants, task, K * N, start_offsets=np.tile(offsets, K),
                              implementation=setup.implementation, seed=env_seed, gust_mix=setup.gust_mix)
    label = (lambda k: "train") if K == 1 else (lambda k: f"train seed {seeds[k]}")
    monitors = [setup.monitor(run, log, stream, label=label(k),
                              window_source=lambda k=k: env.take_window(np.arange(k * N, (k + 1) * N)),
                              refresh_model=lambda k=k: learner.to_sb3(agents, [k], weights_only=True),
                              before_dump=lambda k=k: callback.record_losses(k))
                for k, (run, log) in enumerate(zip(runs, log_metrics))]
    sac = setup.train.sac
    loop = LoopSchedule(total_steps=schedule.total_env_steps(task.n_steps), n_copies=N,
                        train_freq=schedule.train_freq_steps, gradient_steps=schedule.gradient_steps,
                        learning_starts=int(sac.learning_starts), buffer_size=int(sac.buffer_size))
    callback = _FastCallback(agents, monitors)
    start, parts = time.perf_counter(), {}
    update_threads = None if threads is None else threads.for_queue(setup.gate_queue)
    steps = train_ensemble(learner, env, loop, [np.random.default_rng(seed) for seed in seeds], callback,
                           timings=parts, update_threads=update_threads)
    wall = time.perf_counter() - start
    learner.to_sb3(agents)
    for run, agent in zip(runs, agents):
        agent.num_timesteps = steps
        run.train_wall_s, run.ensemble_size, run.update_wall_s = wall, K, parts["update_wall_s"]
        run.env_steps, run.gradient_updates, run.episodes = steps, learner.n_updates, steps / task.n_steps
        run.selection = select_policy(run, setup.selection, stream, report_no_pass)
    return runs


class _FastCallback:
    """Drives the SB3-path monitors (:class:`TrainingMonitor`) from the fast training loop: per batched step
    each agent's monitor sees that agent's finished episodes (as SB3's ``infos``); before a monitor dumps its
    agent's logger, the logger gets the ``train/*`` entries SB3's ``train`` records (the losses of the last
    training round)."""

    def __init__(self, agents, monitors):
        self.agents, self.monitors = agents, monitors

    def on_start(self, learner) -> None:
        self.learner = learner
        for monitor, agent in zip(self.monitors, self.agents):
            monitor.init_callback(agent)
            monitor.on_training_start({}, {})
        self._due_steps, self._due_time = 0, 0.0

    def on_step(self, learner, env_steps: int, finished: list[list[dict]]) -> None:
        # most batched steps have nothing for any monitor to do: calling the K monitors at every one of them cost
        # a tenth of a flap4 training (issue 24); they are called when one has an event due or an episode ended
        if env_steps < self._due_steps and not any(finished) and time.perf_counter() < self._due_time:
            return
        for k, (monitor, agent) in enumerate(zip(self.monitors, self.agents)):
            agent.num_timesteps, agent._n_updates = env_steps, learner.n_updates
            monitor.update_locals({"infos": [{"gla": summary} for summary in finished[k]]})
            monitor.on_step()
        events = [monitor.next_event() for monitor in self.monitors]
        self._due_steps, self._due_time = min(e[0] for e in events), min(e[1] for e in events)

    def record_losses(self, k: int) -> None:
        learner, logger = self.learner, self.agents[k].logger
        losses = learner.round_losses()
        if losses is None:
            return
        logger.record("train/learning_rate", learner.settings.learning_rate)
        logger.record("train/n_updates", learner.n_updates, exclude="tensorboard")
        logger.record("train/ent_coef", float(losses.ent_coef[k]))
        logger.record("train/actor_loss", float(losses.actor[k]))
        logger.record("train/critic_loss", float(losses.critic[k]))
        if learner.settings.learn_ent_coef:
            logger.record("train/ent_coef_loss", float(losses.ent_coef_loss[k]))
        if learner.settings.smoothness.active:
            logger.record("train/smoothness_loss", float(losses.smoothness[k]))

    def on_end(self, learner, env_steps: int) -> None:
        for monitor, agent in zip(self.monitors, self.agents):
            agent.num_timesteps, agent._n_updates = env_steps, learner.n_updates
            monitor.on_training_end()
