"""A checkpoint's own record on the training model (:class:`ChirpCheck`): the deterministic policy on the training
chirp and the spectral radius of its linearised closed loop.

Kept apart from :mod:`pipeline.control.training` so that the checkpoint gates' worker process
(:mod:`pipeline.control.gate_queue`), which evaluates it beside the gates, needs neither torch nor
stable-baselines3 (~2 s of imports per worker start).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.control.task import GLATask
from pipeline.io.ase_model import ASEModel
from pipeline.sim.engine import simulate
from pipeline.sim.stability import closed_loop_matrix, linearised_controller, pole_summary


# Finite-difference steps of the policy Jacobian at the origin for the policy selection. (The verify stage
# uses its own, cfg.verify.stability.fd_step_*: 1e-3 m/s^2 and 1e-5 rad by default.)
_JACOBIAN_STEP_ACC_MS2 = 0.01
_JACOBIAN_STEP_FLAP_RAD = 1e-4


def linearised_spectral_radius(ase_model: ASEModel, actor) -> float:
    """Largest |pole| of the discrete closed loop of ``ase_model`` with the actor's Jacobian at zero
    observation (< 1: the linearised loop is stable). See :mod:`pipeline.sim.stability`."""
    steps = np.array([_JACOBIAN_STEP_ACC_MS2 if name.startswith("acc_") else _JACOBIAN_STEP_FLAP_RAD
                      for name in actor.observation_names])
    linear, _ = linearised_controller(actor, steps)
    matrix = closed_loop_matrix(ase_model, actor.observation_names, actor.command_names, linear)
    return pole_summary(matrix, ase_model.dt).spectral_radius


@dataclass(frozen=True)
class ChirpCheck:
    """A checkpoint's record on the training model: the deterministic policy ``actor -> dict`` on the training
    chirp -- peak-to-peak WRBM [N m] and acc_5a [m/s^2], their traces and the time, decimated by ``decimation``
    -- and the spectral radius of its linearised closed loop on ``ase_model`` (``checkpoint_spectral_radius``) and
    the largest over it and ``other_models`` (``checkpoint_spectral_radius_max``).

    A picklable value, so that the checkpoint gates' worker process evaluates it beside the gates
    (:class:`~pipeline.control.gate_queue.GateQueue`'s ``record``) and the learner's process does not."""

    ase_model: ASEModel
    task: GLATask
    other_models: tuple[ASEModel, ...] = ()
    decimation: int = 10

    @classmethod
    def on(cls, ase_model: ASEModel, task: GLATask, check_models: list[ASEModel] | None = None,
           decimation: int = 10) -> "ChirpCheck":
        """With ``check_models`` (default: the training model only; the training model among them is not
        analysed twice)."""
        return cls(ase_model, task, tuple(m for m in (check_models or ()) if m is not ase_model), decimation)

    def __call__(self, actor) -> dict:
        result = simulate(self.ase_model, actor, self.task.gust, outputs=("Mx", "acc_5a"))
        wrbm, acc = result.output("Mx")[0], result.output("acc_5a")[0]
        own = linearised_spectral_radius(self.ase_model, actor)
        others = [linearised_spectral_radius(m, actor) for m in self.other_models]
        step = self.decimation
        return {"checkpoint_wrbm_p2p": float(np.ptp(wrbm)), "checkpoint_acc_5a_p2p": float(np.ptp(acc)),
                "checkpoint_spectral_radius": own, "checkpoint_spectral_radius_max": max([own] + others),
                "time": result.time[::step], "wrbm": wrbm[::step], "acc_5a": acc[::step]}
