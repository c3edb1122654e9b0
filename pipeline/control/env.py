"""Gymnasium and SB3 environments of the GLA training task.

- :class:`GLAVecEnv`: an SB3 ``VecEnv`` of N copies stepped by one :class:`BatchedGLASimulator` call (used for
  training).
- :class:`GLAEnv`: the same task as a single ``gymnasium.Env`` (for checks, examples and tests).

Episodes end by time limit only (``truncated``), so SB3 bootstraps the value at the episode end.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from pipeline.sim.plant import ModalPlant, modal_form
from pipeline.control.gust_mix import GustMix
from pipeline.control.simulator import BatchedGLASimulator
from pipeline.sim.implementation import ImplementationPlant
from pipeline.control.task import GLATask
from pipeline.io.ase_model import ASEModel

# Normalised observations are O(1); the box bound only documents that they are unbounded in principle.
_OBS_BOUND = np.float32(1e6)


def training_plant(model: ASEModel, task: GLATask) -> ModalPlant:
    """Modal plant of ``model`` with exactly the signals the task needs, for the task's gust."""
    return modal_form(model, task.command_names, BatchedGLASimulator.output_names(task), task.gust)


def _spaces(task: GLATask) -> tuple[spaces.Box, spaces.Box]:
    n_obs = task.n_observations
    observation_space = spaces.Box(-_OBS_BOUND, _OBS_BOUND, shape=(n_obs,), dtype=np.float32)
    action_space = spaces.Box(-1.0, 1.0, shape=(task.n_actions,), dtype=np.float32)
    return observation_space, action_space


def checked_actions(actions, n_copies: int, n_actions: int) -> np.ndarray:
    """``actions`` as a float array (n_copies, n_actions); a wrong shape or a NaN/inf entry is a ValueError
    before it reaches the plant (a NaN would poison that copy's state for the rest of its episode)."""
    actions = np.asarray(actions, dtype=float)
    if actions.size != n_copies * n_actions or (actions.ndim == 2 and actions.shape != (n_copies, n_actions)):
        raise ValueError(f"action: expected shape ({n_copies}, {n_actions}) (copies x flaps), found {actions.shape}")
    actions = actions.reshape(n_copies, n_actions)
    bad = ~np.isfinite(actions)
    if bad.any():
        copy, flap = np.argwhere(bad)[0]
        raise ValueError(f"action: expected finite values in [-1, 1], found {actions[copy, flap]} "
                         f"(copy {copy}, action {flap}; {int(bad.sum())} non-finite entries)")
    return actions


def staggered_offsets(n_copies: int, n_steps: int) -> np.ndarray:
    """Start indices spreading ``n_copies`` evenly over an episode of ``n_steps`` (copy 0 starts at 0)."""
    return (np.arange(n_copies) * n_steps) // n_copies


class GLAVecEnv(VecEnv):
    """N copies of the training task as one SB3 vectorised environment.

    Each finished copy reports SB3's ``info["episode"]`` (``r``, ``l``) and ``info["gla"]`` with the episode's
    peak-to-peak WRBM [N m] and acc_5a [m/s^2]; ``info["terminal_observation"]`` carries the last observation.
    """

    render_mode = None

    def __init__(self, plants: Sequence[ModalPlant], task: GLATask, n_envs: int, stagger: bool = True,
                 implementation: ImplementationPlant | None = None, seed: int = 0, gust_mix: GustMix | None = None):
        observation_space, action_space = _spaces(task)
        super().__init__(n_envs, observation_space, action_space)
        offsets = staggered_offsets(n_envs, task.n_steps) if stagger else None
        self.sim = BatchedGLASimulator(list(plants), task, n_envs, start_offsets=offsets, implementation=implementation,
                                       seed=seed, gust_mix=gust_mix)
        self.task = task
        self._actions = np.zeros((n_envs, task.n_actions))
        # One empty info dict per copy, reused every step: SB3 only reads them, and building n_envs fresh dicts
        # per step costs as much as a tenth of the step. Finished copies get a fresh dict of their own.
        self._no_infos = tuple({} for _ in range(n_envs))

    def reset(self) -> np.ndarray:
        return self.sim.reset().astype(np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = checked_actions(actions, self.num_envs, self.task.n_actions)

    def step_wait(self):
        result = self.sim.step(self._actions)
        infos: list[dict[str, Any]] = list(self._no_infos)
        for summary in result.finished:
            i = summary["copy"]
            infos[i] = {
                "terminal_observation": result.terminal_observation[i].astype(np.float32),
                "TimeLimit.truncated": True,
                "episode": {"r": summary["reward"], "l": summary["length"]},
                "gla": summary,
            }
        return (result.observation.astype(np.float32), result.reward.astype(np.float32), result.done.copy(),
                infos)

    def close(self) -> None:
        pass

    # The copies are not separate objects, so attribute access goes to the one task/simulator.
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


class GLAEnv(gym.Env):
    """One copy of the training task as a gymnasium environment (``start_offset``: first-episode start index)."""

    metadata = {"render_modes": []}

    def __init__(self, plant: ModalPlant, task: GLATask, start_offset: int = 0,
                 implementation: ImplementationPlant | None = None, gust_mix: GustMix | None = None):
        self.observation_space, self.action_space = _spaces(task)
        self.task = task
        self._plant, self._implementation, self._gust_mix = plant, implementation, gust_mix
        self._start_offset = start_offset
        self.sim = BatchedGLASimulator([plant], task, 1, start_offsets=np.array([start_offset]),
                                       implementation=implementation, gust_mix=gust_mix)
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or not self._started:
            self.sim = BatchedGLASimulator([self._plant], self.task, 1,
                                           start_offsets=np.array([self._start_offset]),
                                           implementation=self._implementation, seed=0 if seed is None else seed,
                                           gust_mix=self._gust_mix)
            obs = self.sim.reset()
            self._started = True
        else:
            obs = self.sim._reset_copies(np.array([0]))
        return obs[0].astype(np.float32), {}

    def step(self, action):
        result = self.sim.step(checked_actions(action, 1, self.task.n_actions))
        truncated = bool(result.done[0])
        obs = result.terminal_observation[0] if truncated else result.observation[0]
        info = {"gla": result.finished[0]} if truncated else {}
        return obs.astype(np.float32), float(result.reward[0]), False, truncated, info
