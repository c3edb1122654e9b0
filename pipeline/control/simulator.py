"""Batched simulation of the GLA training task: N copies of the wing stepped in one array operation.

The core of both the SB3 ``VecEnv`` and the single gymnasium environment. Per step and for all copies at once:
the action is scaled to flap commands, the modal plant advances one sample with the gust angle of each copy's
time index, the outputs are formed, the reward (Eqs. 20-22) is evaluated and finished copies are reset.

Sampling convention: the observation at step ``k`` is taken at ``t_k`` with the gust ``g_k`` and the flap
commands of the previous sample still held (the new command is computed from it), so a direct feed-through of
the command into the accelerations acts one sample later, as on the real-time computer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.sim.actuators import delay_in_samples
from pipeline.sim.controllers import push_command
from pipeline.sim.plant import ModalPlant
from pipeline.settings import chain
from pipeline.sim.implementation import ImplementationPlant
from pipeline.control.gust_mix import EpisodeGust, GustMix, draw_episode_gust, episode_gust_response
from pipeline.control.task import GLATask, MONITORED_ACCELERATION, WRBM, reward


@dataclass
class EpisodeStats:
    """Running per-copy statistics: of the current episode (``BatchedGLASimulator.stats``, cleared when a copy
    restarts) or of the training curve's current window (``BatchedGLASimulator.window``, cleared only when the
    window is taken: :meth:`BatchedGLASimulator.take_window`).

    Why windows, not episodes, for the curve: with ``n_envs`` copies stepped together and staggered starts, a
    training of E episodes' worth of steps gives each copy E / n_envs episodes, most of them partial (the default
    recipe: 12 episodes on 20 copies, none complete). A window of ``n_steps`` transitions over a group of staggered
    copies covers every phase of the chirp once, so its reward sum and peak-to-peak loads estimate one episode's.
    """

    reward_sum: np.ndarray
    length: np.ndarray
    wrbm_min: np.ndarray
    wrbm_max: np.ndarray
    acc_min: np.ndarray
    acc_max: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> "EpisodeStats":
        return cls(np.zeros(n), np.zeros(n, dtype=int), np.full(n, np.inf), np.full(n, -np.inf),
                   np.full(n, np.inf), np.full(n, -np.inf))

    def clear(self, copies: np.ndarray) -> None:
        self.reward_sum[copies] = 0.0
        self.length[copies] = 0
        self.wrbm_min[copies], self.wrbm_max[copies] = np.inf, -np.inf
        self.acc_min[copies], self.acc_max[copies] = np.inf, -np.inf

    def add(self, r: np.ndarray, wrbm: np.ndarray, acc: np.ndarray) -> None:
        """One step of every copy: reward (n,), WRBM (n,) [N m], monitored acceleration (n,) [m/s^2]."""
        self.reward_sum += r
        self.length += 1
        np.minimum(self.wrbm_min, wrbm, out=self.wrbm_min)
        np.maximum(self.wrbm_max, wrbm, out=self.wrbm_max)
        np.minimum(self.acc_min, acc, out=self.acc_min)
        np.maximum(self.acc_max, acc, out=self.acc_max)

    def pooled(self, copies: np.ndarray) -> dict:
        """The statistics of ``copies`` taken together: ``steps`` and ``reward`` summed, ``wrbm_p2p`` [N m] and
        ``acc_5a_p2p`` [m/s^2] over all their samples."""
        return {"steps": int(self.length[copies].sum()), "reward": float(self.reward_sum[copies].sum()),
                "wrbm_p2p": float(self.wrbm_max[copies].max() - self.wrbm_min[copies].min()),
                "acc_5a_p2p": float(self.acc_max[copies].max() - self.acc_min[copies].min())}


@dataclass
class StepResult:
    """Outputs of one batched step; arrays have leading dimension n_copies."""

    observation: np.ndarray          # normalised observation after the step (already reset where done)
    reward: np.ndarray
    done: np.ndarray                 # bool: episode ended (time limit)
    terminal_observation: np.ndarray  # normalised observation at the end of the step, before any reset
    finished: list = field(default_factory=list)  # per finished copy: dict of episode statistics


class BatchedGLASimulator:
    """N copies of the training task on one or more modal plants (one per airspeed).

    ``start_offsets`` (n_copies,) int: time index at which each copy's first episode starts (staggering spreads
    the copies over the chirp); later episodes start at 0. With several plants, every episode of every copy
    draws its plant uniformly with ``rng`` (airspeed randomisation). ``implementation``: the actuator and sensor
    chains around the model, their scatter and the flap measurement delay (an :class:`~pipeline.sim.
    implementation.ImplementationPlant`, the very chains verification steps); None = the linear model. ``gust_mix``: each episode of
    each copy draws its own gust (:mod:`pipeline.control.gust_mix`, own random stream; the plants must keep
    their gust path, :func:`pipeline.sim.plant.modal_form`); None or an inactive mix = every episode the task's
    chirp (``episode_gusts`` stays None).

    With an actuator chain, the chain's deflection replaces the model's own first-order actuator exactly as in
    :func:`pipeline.sim.engine.simulate`: the model input of each step is chosen such that the model's actuator
    state lands on the chain's output, ``u = (delta_chain[k+1] - a delta_chain[k]) / b``.
    """

    def __init__(self, plants: list[ModalPlant], task: GLATask, n_copies: int,
                 start_offsets: np.ndarray | None = None,
                 implementation: ImplementationPlant | None = None,
                 seed: int = 0, gust_mix: GustMix | None = None):
        self.task = task
        self.n_copies = n_copies
        self.rng = np.random.default_rng(seed)
        self.implementation = implementation or ImplementationPlant.linear_model()
        n_s, n_a = len(task.sensors), task.n_actions
        self._i_acc = np.arange(n_s)
        self._i_flap = n_s + np.arange(n_a)
        self._i_wrbm = n_s + n_a
        self._i_mon = (task.sensors.index(MONITORED_ACCELERATION) if MONITORED_ACCELERATION in task.sensors
                       else n_s + n_a + 1)
        expected_outputs = self.output_names(task)
        for plant in plants:
            if plant.outputs != expected_outputs or plant.command_names != task.command_names \
                    or len(plant.gust_response) != task.n_steps + 1:
                raise ValueError(f"plant signals {plant.command_names} -> {plant.outputs} do not match the task")
        self.plants = list(plants)
        self.scale = task.observation_scale
        self.start_offsets = (np.zeros(n_copies, dtype=int) if start_offsets is None
                              else np.asarray(start_offsets, dtype=int))
        if self.start_offsets.shape != (n_copies,) or np.any(self.start_offsets < 0) \
                or np.any(self.start_offsets >= task.n_steps):
            raise ValueError("start_offsets must be n_copies time indices inside the episode")

        # One state array per plant, so plants of different sizes need no padding: the rows of the copies on
        # that plant, in ascending copy order (the copies self._rows[p]; copy i is row self._row_of[i] of its
        # plant's array), regrouped when an episode draws a copy's plant -- stepping each plant's array in place
        # instead of gathering and scattering its copies' rows every step halves the step with three plants
        # (issue 24), and each plant still computes on the same rows in the same order, so the bits are those of
        # the gathered rows.
        self.plant_index = np.zeros(n_copies, dtype=int)
        self._rows = [np.arange(n_copies) if p == 0 else np.arange(0) for p in range(len(self.plants))]
        self._row_of = np.arange(n_copies)
        self.z = [plant.initial_state(len(rows)) for plant, rows in zip(self.plants, self._rows)]
        self.time = self.start_offsets.copy()
        self.command = np.zeros((n_copies, n_a))       # command held by the plant input [rad]
        # the policy's last actions, newest first (GLATask.command_history; zero columns without a register)
        self.register = np.zeros((n_copies, task.command_history * n_a))
        # the command filter's states per copy and flap (GLATask.command_filter; none without a filter)
        n_f = 0 if task.command_filter is None else task.command_filter.n_states
        self.filter_state = np.zeros((n_copies, n_a, n_f))
        self.integral = np.zeros((n_copies, n_s))      # integral of the accelerations [m/s]
        self.stats = EpisodeStats.zeros(n_copies)
        self.window = EpisodeStats.zeros(n_copies)
        self.last_outputs = np.zeros((n_copies, len(expected_outputs)))
        self._actuators = self._sensors = self._flap_sensors = None
        chains = self.implementation
        scatter = chains.scatter
        if chains.actuators is not None:
            if any(plant.actuator_lag is None for plant in self.plants):
                raise ValueError("an actuator chain needs models whose actuators are decoupled first-order lags")
            # room in the dead-time buffer for the longest drawn dead time
            room = (int(self._nominal_dead_time().max()) + scatter.dead_time_steps[1]
                    if scatter.dead_time_varies else None)
            self._actuators = chains.actuator_bank(task.dt, n_copies, n_a, max_delay_samples=room)
            self._deflection = np.zeros((n_copies, n_a))   # the chain's output, = the model's actuator state
            self._lag_a = np.empty((n_copies, n_a))
            self._lag_inv_b = np.empty((n_copies, n_a))
            self._set_lags(np.arange(n_copies))
        # own streams for the noise and the effects' scatter, so that switching either on does not change the
        # episodes' plant draws
        # (SeedSequence children depend on their index only: child 3, the gust mix's, leaves 1 and 2 as they were)
        noise_seed, scatter_seed, gust_seed = np.random.SeedSequence(seed).spawn(4)[1:]
        if chains.uses_sensor_chain:
            room = (self._nominal_sensor_delay() + scatter.sensor_delay_steps[1]
                    if scatter.sensor_delay_varies else None)
            self._sensors = chains.sensor_bank(task.dt, n_copies, n_s, np.random.default_rng(noise_seed),
                                               max_delay_samples=room)
        if task.observe_flaps:
            self._flap_sensors = chains.flap_measurement_bank(task.dt, n_copies, n_a)
        self._scatter_rng = np.random.default_rng(scatter_seed)
        self._scatter_copies(np.arange(n_copies))
        # Gust mix: each copy's episode gust response (n_copies, n_steps + 1, n_y), drawn at every reset.
        self.gust_mix = gust_mix if gust_mix is not None and gust_mix.active else None
        self.episode_gusts: list[EpisodeGust | None] | None = None
        self._gust_response = None
        if self.gust_mix is not None:
            if any(plant.gust_path is None for plant in self.plants):
                raise ValueError("a gust mix needs plants that keep their gust path (pipeline.sim.plant.modal_form)")
            self._gust_rng = np.random.default_rng(gust_seed)
            self._gust_response = np.zeros((n_copies, task.n_steps + 1, len(expected_outputs)))
            self.episode_gusts = [None] * n_copies

    @staticmethod
    def output_names(task: GLATask) -> tuple[str, ...]:
        """Plant outputs the simulator needs: sensors, active flaps, WRBM, and acc_5a for monitoring."""
        extra = () if MONITORED_ACCELERATION in task.sensors else (MONITORED_ACCELERATION,)
        return task.sensors + task.flaps + (WRBM,) + extra

    # ---- episode control -----------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Reset all copies to their start offsets; returns the normalised observation (n_copies, n_obs)."""
        self.time = self.start_offsets.copy()
        return self._reset_copies(np.arange(self.n_copies), first=True)

    def _reset_copies(self, copies: np.ndarray, first: bool = False) -> np.ndarray:
        if not first:
            self.time[copies] = 0
        if len(self.plants) == 1:
            self.z[0][copies] = 0.0
        self.command[copies] = 0.0
        self.register[copies] = 0.0
        self.filter_state[copies] = 0.0
        self.integral[copies] = 0.0
        self.stats.clear(copies)
        if len(self.plants) > 1:
            self.plant_index[copies] = self.rng.integers(len(self.plants), size=len(copies))
            self._regroup(copies)
        if self.gust_mix is not None:
            self._draw_gusts(copies)
        if self._actuators is not None:
            self._actuators.clear_runs(copies)
            self._deflection[copies] = 0.0
            self._set_lags(copies)
        if self._sensors is not None:
            self._sensors.clear_runs(copies)
        if self._flap_sensors is not None:
            self._flap_sensors.clear_runs(copies)
        if not first:
            self._scatter_copies(copies)
        y = self._outputs(copies)
        self.last_outputs[copies] = y
        # A reset of all copies is a measurement like any other (as the verification engine's first sample); a
        # copy restarting alone sees its rest state without the sensor chain (the chain steps all copies at once).
        return self._observe(y, measure=first, copies=copies)

    # ---- one step ------------------------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> StepResult:
        """Advance all copies one sample with ``actions`` (n_copies, n_a) in [-1, 1]."""
        task = self.task
        action = np.clip(actions, -1.0, 1.0)
        push_command(self.register, action)       # what the deployed actor does with its own action
        command = action * task.max_deflection
        if task.command_filter is not None:
            command, self.filter_state = task.command_filter.step(self.filter_state, command)
        if self._actuators is not None:
            command = self._through_actuator_chain(command)
        self.command = command
        self._advance()
        self.time += 1
        previous_flaps = self.last_outputs[:, self._i_flap]
        y = self._outputs()
        self.last_outputs = y

        acc = y[:, self._i_acc]
        self.integral += acc * task.dt
        flap_rates = (y[:, self._i_flap] - previous_flaps) / task.dt if task.reward.flap_rate > 0.0 else None
        r = reward(acc, self.integral, y[:, self._i_flap], task.reward, flap_rates)
        obs = self._observe(y, measure=True)
        self._update_stats(r, y)

        done = self.time >= task.n_steps
        result = StepResult(observation=obs, reward=r, done=done, terminal_observation=obs)
        if done.any():
            copies = np.flatnonzero(done)
            result.terminal_observation = obs.copy()
            result.finished = [self._episode_summary(i) for i in copies]
            obs[copies] = self._reset_copies(copies)
        return result

    def _regroup(self, copies: np.ndarray) -> None:
        """Each plant's state array for the plants the ``copies`` (just reset, so at rest) have drawn: the other
        copies keep their rows and states, in ascending copy order."""
        reset = np.zeros(self.n_copies, dtype=bool)
        reset[copies] = True
        z, rows = [], []
        for p, plant in enumerate(self.plants):
            mine = np.flatnonzero(self.plant_index == p)
            state = plant.initial_state(len(mine))
            kept = ~reset[mine]                      # on this plant before the reset too: their rows move
            state[kept] = self.z[p][self._row_of[mine[kept]]]
            z.append(state), rows.append(mine)
        for mine in rows:
            self._row_of[mine] = np.arange(len(mine))
        self.z, self._rows = z, rows

    def _plant_groups(self, copies: np.ndarray | None):
        """Per plant ``(plant, where, state)``: the positions ``where`` among ``copies`` (default all) of the
        copies on plant p, in the order of ``copies``, and their states (rows of ``self.z[p]``)."""
        for p, plant in enumerate(self.plants):
            if copies is None:
                yield plant, self._rows[p], self.z[p]
            else:
                where = np.flatnonzero(self.plant_index[copies] == p)
                yield plant, where, self.z[p][self._row_of[copies[where]]]

    def _advance(self) -> None:
        if len(self.plants) == 1:
            self.z[0] = self.plants[0].step(self.z[0], self.command)
            return
        for p, plant in enumerate(self.plants):
            self.z[p] = plant.step(self.z[p], self.command[self._rows[p]])

    def _outputs(self, copies: np.ndarray | None = None) -> np.ndarray:
        rows_all = slice(None) if copies is None else copies
        command, time = self.command[rows_all], self.time[rows_all]
        if self._gust_response is not None:
            return self._mixed_outputs(copies, command, time)
        if len(self.plants) == 1:
            return self.plants[0].output(self.z[0][rows_all], command, time)
        y = np.empty((len(command), len(self.plants[0].outputs)))
        for plant, where, state in self._plant_groups(copies):
            y[where] = plant.output(state, command[where], time[where])
        return y

    def _mixed_outputs(self, copies: np.ndarray | None, command: np.ndarray, time: np.ndarray) -> np.ndarray:
        """:meth:`_outputs` with each copy's own episode gust: flap path plus the copy's gust response."""
        rows_all = slice(None) if copies is None else copies
        gust = self._gust_response[np.arange(self.n_copies)[rows_all], time]
        if len(self.plants) == 1:
            return self.plants[0].flap_output(self.z[0][rows_all], command) + gust
        y = np.empty((len(command), len(self.plants[0].outputs)))
        for plant, where, state in self._plant_groups(copies):
            y[where] = plant.flap_output(state, command[where])
        return y + gust

    def _draw_gusts(self, copies: np.ndarray) -> None:
        """Each copy's gust for its next episode (:func:`pipeline.control.gust_mix.draw_episode_gust`) and the
        outputs due to it, on the copy's plant (its airspeed sets the 1-cos gusts' length in time)."""
        task = self.task
        for i in np.atleast_1d(copies):
            plant = self.plants[self.plant_index[i]]
            episode = draw_episode_gust(self.gust_mix, self._gust_rng, task.n_steps, task.dt, plant.airspeed)
            self.episode_gusts[i] = episode
            self._gust_response[i] = episode_gust_response(plant, episode, task.n_steps)

    def episode_gust_angle(self, copy: int) -> np.ndarray:
        """The gust angle history (n_steps,) [rad] of the copy's current episode (the task's chirp without a
        gust mix)."""
        if self.episode_gusts is None:
            return self.task.gust
        return self.episode_gusts[copy].angle(self.task.gust)

    def _observe(self, y: np.ndarray, measure: bool = False, copies: np.ndarray | None = None) -> np.ndarray:
        """Normalised observation from the outputs ``y``. ``measure``: the step's measurement, through the sensor
        chain (which advances once per step, for all copies together); a reset observes the rest state as is."""
        n_obs = len(self.task.observation_names)
        if (self._sensors is None and self._flap_sensors is None) or not measure:
            return self._with_register(y[:, :n_obs] / self.scale, copies)
        obs = y[:, :n_obs].copy()
        if self._sensors is not None:
            obs[:, self._i_acc] = self._sensors.step(np.ascontiguousarray(obs[:, self._i_acc]))
        if self._flap_sensors is not None:
            obs[:, self._i_flap] = self._flap_sensors.step(np.ascontiguousarray(obs[:, self._i_flap]))
        return self._with_register(obs / self.scale, copies)

    def _with_register(self, measured: np.ndarray, copies: np.ndarray | None) -> np.ndarray:
        """The normalised measurements of ``copies`` (default all) followed by their command register
        (:attr:`GLATask.register_names`)."""
        if not self.register.shape[1]:
            return measured
        return np.hstack([measured, self.register if copies is None else self.register[copies]])

    def _through_actuator_chain(self, command: np.ndarray) -> np.ndarray:
        """The model input that puts the model's actuator state on the chain's deflection for ``command``."""
        deflection = self._actuators.step(np.ascontiguousarray(command, dtype=float))
        applied = (deflection - self._lag_a * self._deflection) * self._lag_inv_b
        self._deflection = deflection
        return applied

    def _scatter_copies(self, copies: np.ndarray) -> None:
        """Draw the effects' values of the copies' next episode (:class:`EffectScatter`)."""
        scatter = self.implementation.scatter
        rng, n = self._scatter_rng, len(copies)
        if self._actuators is not None and scatter.actuators_vary:
            params, n_a = self.implementation.actuators, self.task.n_actions
            factor = lambda r: rng.uniform(1.0 - r, 1.0 + r, size=(n, n_a))  # noqa: E731
            values = {}
            # the chain's table says which elements scatter and how; the draws go relative spreads first, then
            # gains, each in the table's order (the random stream of a training depends on it)
            for e in chain.scattered("relative"):
                spread, nominal = getattr(scatter, e.scatter.key), params.per_flap(e.param, n_a)
                if spread > 0 and nominal is not None:
                    values[e.param] = nominal * factor(spread)
            for e in chain.scattered("gain_db"):
                if getattr(scatter, e.scatter.key) != (0.0, 0.0):
                    nominal = params.per_flap(e.param, n_a)
                    gain_db = rng.uniform(*getattr(scatter, e.scatter.key), size=(n, n_a))
                    values[e.param] = (e.default if nominal is None else nominal) * 10.0 ** (gain_db / 20.0)
            self._actuators.vary_runs(copies, **values)
        if self._sensors is not None and scatter.noise_varies:
            self._sensors.scale_noise(copies, rng.uniform(*scatter.noise_scale, size=n))
        # the delays' draws come after the others, and only when they are on (the other draws stay as they were)
        if self._actuators is not None and scatter.dead_time_varies:
            steps = rng.integers(scatter.dead_time_steps[0], scatter.dead_time_steps[1] + 1, size=(n, 1))
            samples = np.maximum(self._nominal_dead_time()[None, :] + steps, 0)
            self._actuators.vary_runs(copies, dead_time_s=samples * self.task.dt)
        if self._sensors is not None and scatter.sensor_delay_varies:
            steps = rng.integers(scatter.sensor_delay_steps[0], scatter.sensor_delay_steps[1] + 1, size=n)
            self._sensors.vary_delay(copies, np.maximum(self._nominal_sensor_delay() + steps, 0))

    def _nominal_dead_time(self) -> np.ndarray:
        """The actuators' nominal dead time in whole samples, (n_a,) (as the chain rounds it)."""
        return delay_in_samples(self.implementation.actuators.dead_time_s, self.task.dt, self.task.n_actions)

    def _nominal_sensor_delay(self) -> int:
        """The accelerometers' nominal delay in whole samples (as the sensor chain rounds it)."""
        return int(delay_in_samples(self.implementation.sensor_delay_s, self.task.dt, 1)[0])

    def _set_lags(self, copies: np.ndarray) -> None:
        """The model actuator lag of each copy's plant (they differ only if the models' actuators do)."""
        for p, plant in enumerate(self.plants):
            rows = copies[self.plant_index[copies] == p]
            a, b = plant.actuator_lag
            self._lag_a[rows], self._lag_inv_b[rows] = a, 1.0 / b

    def _update_stats(self, r: np.ndarray, y: np.ndarray) -> None:
        wrbm, acc = y[:, self._i_wrbm], y[:, self._i_mon]
        self.stats.add(r, wrbm, acc)
        self.window.add(r, wrbm, acc)

    def take_window(self, copies: np.ndarray | None = None) -> dict:
        """The training-curve window of ``copies`` (default all; an agent's group in an ensemble) since it was last
        taken: ``steps`` transitions, their ``reward`` sum, ``wrbm_p2p`` [N m] and ``acc_5a_p2p`` [m/s^2] over all
        of them (:meth:`EpisodeStats.pooled`); starts a new window for those copies."""
        copies = np.arange(self.n_copies) if copies is None else np.asarray(copies)
        summary = self.window.pooled(copies)
        self.window.clear(copies)
        return summary

    def _episode_summary(self, i: int) -> dict:
        s = self.stats
        return {"copy": int(i), "reward": float(s.reward_sum[i]), "length": int(s.length[i]),
                "wrbm_p2p": float(s.wrbm_max[i] - s.wrbm_min[i]),
                "acc_5a_p2p": float(s.acc_max[i] - s.acc_min[i]),
                "airspeed": float(self.plants[self.plant_index[i]].airspeed)}
