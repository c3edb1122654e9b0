"""The controllers that run in a closed loop, behind the shared Controller interface, and their files.

These are the run-time forms -- what a real-time computer executes -- each with a compiled form in
:mod:`pipeline.sim.compiled` (declared by the class attribute ``compiled_kind``). How they are designed or
trained lives above (:mod:`pipeline.control.export` turns a trained SAC policy into a
:class:`SACNumpyActor`; :mod:`pipeline.baselines` designs the linear ones).

- ``sac_numpy_actor``: the deterministic SAC actor in plain NumPy.

Two kinds cover every model-based baseline:

- ``static_gain``: ``u = sat(K y)``, a constant matrix from measurements to flap commands (the SAC policy's
  own feedback structure without the network's nonlinearity).
- ``linear_state_space``: a discrete-time dynamic controller sampled at ``dt``::

      u[k]    = sat(C x[k] + D y[k])
      x[k+1]  = A x[k] + B y[k] + E (u[k] - (C x[k] + D y[k]))

  ``E`` (n_x, n_cmd) feeds the clipping error back into the controller state (observer-based anti-windup:
  an LQG estimator then sees the command that was really applied); it is zero for filters without a model.

``sat`` clips every command to ``+/- command_limit`` [rad] (the +/-10 deg authority of the SAC actor).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pathlib import Path

from pipeline.sim.controller import Controller, save_controller_file
from pipeline.sim.filters import CommandFilter
from pipeline.sim.stability import central_differences, static_gain_state_space


# ---- the registry of file kinds ---------------------------------------------------------------------------
# kind -> ``loader(arrays: dict[str, np.ndarray], meta: dict) -> Controller``; this module registers its own kinds
# when imported, so load_controller needs no prior import.
_LOADERS: dict[str, "callable"] = {}


def register_controller_kind(kind: str, loader) -> None:
    """Register ``loader(arrays: dict[str, np.ndarray], meta: dict) -> Controller`` for ``kind``."""
    _LOADERS[kind] = loader


def load_controller(path) -> Controller:
    """Load any controller file written by :func:`~pipeline.sim.controller.save_controller_file`."""
    import json

    from pipeline.io.errors import InputError, MissingInputError

    path = Path(path)
    if not path.exists():
        raise MissingInputError(path, "(file)", "a controller .npz file", "no such file")
    with np.load(path, allow_pickle=False) as data:
        if "meta" not in data:
            raise InputError(path, "meta", "a JSON metadata entry", "missing")
        meta = json.loads(str(data["meta"]))
        arrays = {k: data[k] for k in data.files if k != "meta"}
    kind = meta.get("kind")
    if kind not in _LOADERS:
        raise InputError(path, "meta.kind", f"one of {sorted(_LOADERS)}", repr(kind))
    return _LOADERS[kind](arrays, meta)


class StaticGainController:
    """``u = clip(K y, -limit, limit)``; ``K`` has shape (n_cmd, n_obs) in rad per observation unit."""

    kind = "static_gain"
    compiled_form = "static_gain"

    def __init__(self, gain: np.ndarray, observation_names: Sequence[str], command_names: Sequence[str],
                 dt: float, command_limit: float, info: dict | None = None):
        self.gain = np.atleast_2d(np.asarray(gain, dtype=float))
        self.observation_names = tuple(observation_names)
        self.command_names = tuple(command_names)
        self.dt = float(dt)
        self.command_limit = float(command_limit)
        self.info = dict(info or {})
        if self.gain.shape != (len(self.command_names), len(self.observation_names)):
            raise ValueError(f"gain shape {self.gain.shape} does not match "
                             f"({len(self.command_names)} commands, {len(self.observation_names)} observations)")

    def reset(self, n_runs: int) -> None:
        """A static map has no state."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(obs, dtype=float) @ self.gain.T, -self.command_limit, self.command_limit)

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The controller as discrete matrices (A, B, C, D) with no state, for linear analysis."""
        return static_gain_state_space(self.gain.copy())

    def save(self, path) -> None:
        save_controller_file(path, self.kind, _common_meta(self), {"gain": self.gain})


class LinearStateSpaceController:
    """Discrete dynamic controller (see module docstring); matrices in rad and observation units."""

    kind = "linear_state_space"
    compiled_form = "linear_state_space"

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 observation_names: Sequence[str], command_names: Sequence[str], dt: float,
                 command_limit: float, E: np.ndarray | None = None, info: dict | None = None):
        self.A, self.B, self.C, self.D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
        n_x, n_obs, n_cmd = self.A.shape[0], len(observation_names), len(command_names)
        self.A = self.A.reshape(n_x, n_x)
        self.B = self.B.reshape(n_x, n_obs)
        self.C = self.C.reshape(n_cmd, n_x)
        self.D = self.D.reshape(n_cmd, n_obs)
        self.E = np.zeros((n_x, n_cmd)) if E is None else np.asarray(E, dtype=float).reshape(n_x, n_cmd)
        self.observation_names = tuple(observation_names)
        self.command_names = tuple(command_names)
        self.dt = float(dt)
        self.command_limit = float(command_limit)
        self.info = dict(info or {})
        self._x = np.zeros((1, n_x))

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def reset(self, n_runs: int) -> None:
        self._x = np.zeros((n_runs, self.n_states))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=float)
        if self._x.shape[0] != obs.shape[0]:
            self.reset(obs.shape[0])
        unclipped = self._x @ self.C.T + obs @ self.D.T
        command = np.clip(unclipped, -self.command_limit, self.command_limit)
        self._x = self._x @ self.A.T + obs @ self.B.T + (command - unclipped) @ self.E.T
        return command

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the unsaturated controller, for linear analysis."""
        return self.A.copy(), self.B.copy(), self.C.copy(), self.D.copy()

    def save(self, path) -> None:
        save_controller_file(path, self.kind, _common_meta(self),
                             {"A": self.A, "B": self.B, "C": self.C, "D": self.D, "E": self.E})


def _common_meta(controller) -> dict:
    return {
        "observation_names": list(controller.observation_names),
        "command_names": list(controller.command_names),
        "dt": controller.dt,
        "command_limit_rad": controller.command_limit,
        "info": controller.info,
    }


def _load_static_gain(arrays: dict, meta: dict) -> StaticGainController:
    return StaticGainController(arrays["gain"], meta["observation_names"], meta["command_names"], meta["dt"],
                                meta["command_limit_rad"], meta.get("info"))


def _load_linear_state_space(arrays: dict, meta: dict) -> LinearStateSpaceController:
    return LinearStateSpaceController(arrays["A"], arrays["B"], arrays["C"], arrays["D"],
                                      meta["observation_names"], meta["command_names"], meta["dt"],
                                      meta["command_limit_rad"], E=arrays.get("E"), info=meta.get("info"))


register_controller_kind(StaticGainController.kind, _load_static_gain)
register_controller_kind(LinearStateSpaceController.kind, _load_linear_state_space)


# ---- the SAC actor ---------------------------------------------------------------------------------------

SAC_ACTOR_KIND = "sac_numpy_actor"


def push_command(register: np.ndarray, action: np.ndarray) -> None:
    """Shift a command register (n, N n_cmd) by one sample, in place, and put ``action`` (n, n_cmd) in front:
    the newest sample first (:attr:`SACNumpyActor.command_history`). No-op for an empty register."""
    n_cmd = action.shape[1]
    if register.shape[1]:
        register[:, n_cmd:] = register[:, :-n_cmd]
        register[:, :n_cmd] = action


class SACNumpyActor:
    """Deterministic SAC actor in plain NumPy: ReLU trunk, ReLU mean branch, tanh, scaling.

    ``layers``: list of ``(W (n_in, n_out), b (n_out,))`` in evaluation order; ReLU after every layer except
    the last. The network is evaluated in float32, the precision it was trained in (so that it reproduces the
    SB3 policy to round-off); normalisation and scaling are float64. ``observation_scale`` (n_obs,) divides the
    physical observation; ``max_deflection`` [rad] multiplies the squashed action.

    ``command_history`` N > 0: a command register (:attr:`pipeline.control.task.GLATask.command_history`). The
    network's input is then the normalised observation followed by the actor's own last N squashed actions,
    newest first, every command per sample (``n_obs + N n_cmd`` inputs); the register is the controller's state,
    one per run, cleared by :meth:`reset` and shifted at every call.

    ``command_filter`` (a :class:`~pipeline.sim.filters.CommandFilter`): a fixed filter on each scaled action
    before it leaves the controller as the flap command; its states are the controller's too. Without a register
    and a filter the actor is a static map.
    """

    compiled_form = "mlp"

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], observation_scale: np.ndarray,
                 max_deflection: float, observation_names: tuple[str, ...], command_names: tuple[str, ...],
                 dt: float, command_history: int = 0, command_filter: CommandFilter | None = None):
        self.layers = [(np.ascontiguousarray(W, dtype=np.float32), np.asarray(b, dtype=np.float32))
                       for W, b in layers]
        self._hidden, self._output = self.layers[:-1], self.layers[-1]
        self.observation_scale = np.asarray(observation_scale, dtype=float)
        self.max_deflection = float(max_deflection)
        self.observation_names = tuple(observation_names)
        self.command_names = tuple(command_names)
        self.dt = float(dt)
        self.command_history = int(command_history)
        n_in = len(self.observation_names) + self.n_register
        if self.layers[0][0].shape[0] != n_in:
            raise ValueError(f"actor's first layer takes {self.layers[0][0].shape[0]} inputs, its observations and "
                             f"command register {n_in}")
        self.command_filter = command_filter
        self.reset(1)

    @property
    def n_register(self) -> int:
        """Length of the command register: ``command_history`` samples of every command."""
        return self.command_history * len(self.command_names)

    @property
    def n_filter_states(self) -> int:
        """States of the command filter over all commands (0 without one)."""
        return 0 if self.command_filter is None else self.command_filter.n_states * len(self.command_names)

    @property
    def is_static(self) -> bool:
        return not (self.n_register or self.n_filter_states)

    def reset(self, n_runs: int) -> None:
        """Clear the command register and filter states of ``n_runs`` runs (a static actor has none)."""
        self.register = np.zeros((n_runs, self.n_register))
        n_f = 0 if self.command_filter is None else self.command_filter.n_states
        self.filter_state = np.zeros((n_runs, len(self.command_names), n_f))

    def action(self, network_input: np.ndarray) -> np.ndarray:
        """Squashed mean action in [-1, 1], shape (n, n_a), for the network's input (n, n_obs + n_register):
        normalised observations, then the command register."""
        x = np.asarray(network_input, dtype=np.float32)
        for W, b in self._hidden:
            x = x @ W
            x += b
            np.maximum(x, 0.0, out=x)
        x = x @ self._output[0]
        x += self._output[1]
        return np.tanh(x, out=x).astype(float)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Flap commands [rad], shape (n_runs, n_cmd), for physical measurements (n_runs, n_obs)."""
        normalised = obs / self.observation_scale
        if self.is_static:
            return self.action(normalised) * self.max_deflection
        if self.register.shape[0] != len(normalised):
            raise ValueError(f"controller state holds {self.register.shape[0]} runs, the observation "
                             f"{len(normalised)}: reset(n_runs) first")
        a = self.action(np.hstack([normalised, self.register]) if self.n_register else normalised)
        push_command(self.register, a)
        command = a * self.max_deflection
        if self.command_filter is None:
            return command
        command, self.filter_state = self.command_filter.step(self.filter_state, command)
        return command

    def linearisation(self, steps: np.ndarray, register_step: float = 1e-4) -> tuple:
        """The actor linearised at zero observation and empty state, as the discrete controller
        ``(A, B, C, D)`` of :mod:`pipeline.sim.stability` (states: the register, normalised actions, then the
        command filter's, channel by channel), and its output there (n_cmd,) [rad]. Central finite differences
        of the network: ``steps`` (n_obs,) in the observations' units, ``register_step`` in action units.
        Without register and filter ``A``, ``B``, ``C`` are empty and ``D`` is the Jacobian."""
        steps = np.asarray(steps, dtype=float)
        n_obs, n_r, n_cmd = len(self.observation_names), self.n_register, len(self.command_names)
        input_steps = np.concatenate([steps / self.observation_scale, np.full(n_r, register_step)])
        J, a0 = central_differences(self.action, input_steps)               # d action / d input (n_cmd, n_in)
        J_obs = J[:, :n_obs] / self.observation_scale                         # per physical unit
        J_reg = J[:, n_obs:]
        # x[k+1] = shift(x[k]) with the new action in front; the new action is J_obs y + J_reg x
        shift, front = np.eye(n_r, k=-n_cmd), np.eye(n_r, n_cmd)
        A = shift + front @ J_reg
        B = front @ J_obs
        C = self.max_deflection * J_reg
        D = self.max_deflection * J_obs
        u0 = a0 * self.max_deflection
        if self.command_filter is None:
            return (A, B, C, D), u0
        # in series: the filter's copies after the network (states [register; filter])
        Af, Bf, Cf, Df = self.command_filter.channels(n_cmd)
        n_f = Af.shape[0]
        A_series = np.block([[A, np.zeros((n_r, n_f))], [Bf @ C, Af]])
        B_series = np.vstack([B, Bf @ D])
        C_series = np.hstack([Df @ C, Cf])
        D_series = Df @ D
        return (A_series, B_series, C_series, D_series), u0 * self.command_filter.D

    def save(self, path: str | Path) -> None:
        arrays = {}
        for i, (W, b) in enumerate(self.layers):
            arrays[f"W{i}"], arrays[f"b{i}"] = W, b
        arrays["observation_scale"] = self.observation_scale
        meta = {"observation_names": list(self.observation_names), "command_names": list(self.command_names),
                "dt": self.dt, "max_deflection_rad": self.max_deflection, "n_layers": len(self.layers),
                "activation": "relu", "output": "tanh"}
        if self.command_history:    # absent for a static actor: its files stay as they were
            meta["command_history"] = self.command_history
        if self.command_filter is not None:
            meta["command_filter"] = self.command_filter.as_dict()
        save_controller_file(path, SAC_ACTOR_KIND, meta, arrays)


def _load_sac_actor(arrays: dict, meta: dict) -> SACNumpyActor:
    layers = [(arrays[f"W{i}"], arrays[f"b{i}"]) for i in range(int(meta["n_layers"]))]
    return SACNumpyActor(layers, arrays["observation_scale"], meta["max_deflection_rad"],
                         tuple(meta["observation_names"]), tuple(meta["command_names"]), meta["dt"],
                         int(meta.get("command_history", 0)),
                         CommandFilter.from_dict(meta["command_filter"]) if "command_filter" in meta else None)


register_controller_kind(SAC_ACTOR_KIND, _load_sac_actor)
