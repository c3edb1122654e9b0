"""The controller schedule of a closed-loop simulation: which controller is active at each sample.

A schedule is an int array ``(n_runs, n_t)`` of controller indices, :data:`OFF` where none is active (all flap
commands zero). The NumPy engine (:mod:`pipeline.sim.engine`) and the compiled one (:mod:`pipeline.sim.compiled`)
both read it; it lives below both so that neither has to import the other for it.
"""

from __future__ import annotations

import numpy as np

OFF = -1
"""Schedule value meaning 'no controller active' (all flap commands zero)."""


def schedule_array(schedule, n_controllers: int, n_runs: int, n_t: int) -> np.ndarray:
    """Normalise a schedule to an int array (n_runs, n_t): controller index per sample, ``OFF`` = none.

    ``schedule``: None (controller 0 throughout; every sample ``OFF`` when there is no controller), a boolean
    array (one controller: on where True), or controller indices; broadcast to ``(n_runs, n_t)``."""
    if n_controllers == 0:
        return np.full((n_runs, n_t), OFF, dtype=int)
    if schedule is None:
        return np.zeros((n_runs, n_t), dtype=int)
    schedule = np.asarray(schedule)
    if schedule.dtype == bool:
        if n_controllers != 1:
            raise ValueError("a boolean schedule needs exactly one controller; use controller indices")
        schedule = np.where(schedule, 0, OFF)
    schedule = np.broadcast_to(schedule.astype(int), (n_runs, n_t))
    if schedule.min() < OFF or schedule.max() >= n_controllers:
        raise ValueError(f"schedule values must lie in [{OFF}, {n_controllers - 1}]")
    return schedule
