"""The actuator chain over whole command records, open loop (the ground-test rig, the identification's fits).

:func:`simulate_actuators` runs the chain of :class:`~pipeline.sim.actuators.ActuatorBank`, started from rest,
over a whole record through its compiled form (:func:`pipeline.sim.compiled.actuator_record`): one definition of
the chain, two engines that a test holds equal. It sits above both :mod:`~pipeline.sim.actuators` (the chain) and
:mod:`~pipeline.sim.compiled` (which packs the chain's banks), so that neither imports the other back.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.actuators import ActuatorBank, ActuatorParams


def simulate_actuators(commands: np.ndarray, params: ActuatorParams, dt: float) -> np.ndarray:
    """Whole-record actuator chain: commands ``(n_t, n_flaps)`` [rad] -> deflections ``(n_t, n_flaps)`` [rad],
    sampled every ``dt`` [s] (e.g. 1e-4 s for the 10 kHz rig)."""
    from pipeline.sim.compiled import actuator_record  # numba: imported (and compiled, cached) on first use

    commands = np.ascontiguousarray(commands, dtype=float)
    return actuator_record(ActuatorBank(params, dt, 1, commands.shape[1]), commands)
