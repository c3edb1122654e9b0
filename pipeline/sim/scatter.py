"""Domain randomisation of the implementation effects: the spreads a training draws each episode's actuator
and sensor parameters from (``train.plant.scatter``).

A property of the plant (:class:`pipeline.sim.implementation.ImplementationPlant`), stepped by the training
simulator (:class:`pipeline.control.simulator.BatchedGLASimulator`), which draws the values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EffectScatter:
    """Domain randomisation of the implementation effects: every episode of every copy draws its own values.

    Relative spreads ``r`` draw a factor uniformly in ``[1 - r, 1 + r]`` on the nominal value of each flap
    (``time_constant``, ``rate_limit``, ``backlash``); ``noise_scale = (lo, hi)`` draws the accelerometer noise
    level as a factor in ``[lo, hi]`` of the nominal one; ``loop_gain_db = (lo, hi)`` draws the actuator's
    deflection per command (its scaling) log-uniformly between ``lo`` and ``hi`` dB of the nominal -- a policy
    that learns to stay stable for loop gains up to ``hi`` dB has that much gain margin by construction.
    ``dead_time_steps = (lo, hi)`` and ``sensor_delay_steps = (lo, hi)`` add a whole number of samples, drawn
    uniformly from ``lo .. hi`` (both included), to the nominal actuator dead time (every flap of the copy the
    same number: the delay of the loop, not of one servo) and to the nominal accelerometer delay: the chains step
    in whole samples of the model's ``dt`` (the nominal delays are rounded to them), so a delay scatter is a
    number of samples, not a factor; ``lo`` may be negative down to minus the nominal delay. Zero spreads,
    ``(1, 1)`` / ``(0, 0)`` are no randomisation.
    """

    time_constant: float = 0.0
    rate_limit: float = 0.0
    backlash: float = 0.0
    noise_scale: tuple[float, float] = (1.0, 1.0)
    loop_gain_db: tuple[float, float] = (0.0, 0.0)
    dead_time_steps: tuple[int, int] = (0, 0)
    sensor_delay_steps: tuple[int, int] = (0, 0)

    def __post_init__(self):
        for name in ("time_constant", "rate_limit", "backlash"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} spread must lie in [0, 1), got {getattr(self, name)}")
        lo, hi = self.noise_scale
        if not 0.0 <= lo <= hi:
            raise ValueError(f"noise_scale must be 0 <= lo <= hi, got {self.noise_scale}")
        if not self.loop_gain_db[0] <= self.loop_gain_db[1]:
            raise ValueError(f"loop_gain_db must be lo <= hi, got {self.loop_gain_db}")
        for name in ("dead_time_steps", "sensor_delay_steps"):
            lo, hi = getattr(self, name)
            if not (isinstance(lo, (int, np.integer)) and isinstance(hi, (int, np.integer)) and lo <= hi):
                raise ValueError(f"{name} must be whole samples lo <= hi, got {getattr(self, name)}")
            object.__setattr__(self, name, (int(lo), int(hi)))

    @property
    def actuators_vary(self) -> bool:
        return (self.time_constant > 0 or self.rate_limit > 0 or self.backlash > 0
                or self.loop_gain_db != (0.0, 0.0))

    @property
    def noise_varies(self) -> bool:
        return self.noise_scale != (1.0, 1.0)

    @property
    def dead_time_varies(self) -> bool:
        return self.dead_time_steps != (0, 0)

    @property
    def sensor_delay_varies(self) -> bool:
        return self.sensor_delay_steps != (0, 0)
