"""Domain randomisation of the implementation effects: the spreads a training draws each episode's actuator
and sensor parameters from (``train.plant.scatter``).

A property of the plant (:class:`pipeline.sim.implementation.ImplementationPlant`), stepped by the training
simulator (:class:`pipeline.control.simulator.BatchedGLASimulator`), which draws the values.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.settings import chain
from pipeline.settings.train import ScatterConfig


_WHOLE_SAMPLES = (*(e.scatter.key for e in chain.scattered("steps")), "sensor_delay_steps")
"""The ranges in whole samples (ints); the other ranges are floats."""

_Spreads = dataclasses.make_dataclass(
    "_Spreads",
    [*((e.scatter.key, float, 0.0) for e in chain.scattered("relative")),
     ("noise_scale", tuple[float, float], (1.0, 1.0)),
     *((e.scatter.key, tuple[float, float], (0.0, 0.0)) for e in chain.scattered("gain_db")),
     *((e.scatter.key, tuple[int, int], (0, 0)) for e in chain.scattered("steps")),
     ("sensor_delay_steps", tuple[int, int], (0, 0))],
    frozen=True)
"""The fields of :class:`EffectScatter`, generated from the chain's table in the order of ``train.plant.scatter``
(:class:`pipeline.settings.train.ScatterConfig`), so that a new element's scatter is its row of the table."""


@dataclass(frozen=True)
class EffectScatter(_Spreads):
    """Domain randomisation of the implementation effects: every episode of every copy draws its own values.

    The actuator chain's spreads are the ``scatter`` entries of :data:`pipeline.settings.chain.CHAIN`, by kind
    (:class:`pipeline.settings.chain.Scatter`). Relative spreads ``r`` draw a factor uniformly in
    ``[1 - r, 1 + r]`` on the nominal value of each flap (``time_constant``, ``rate_limit``, ``backlash``);
    ``loop_gain_db = (lo, hi)`` draws the actuator's deflection per command (its scaling) log-uniformly between
    ``lo`` and ``hi`` dB of the nominal -- a policy that learns to stay stable for loop gains up to ``hi`` dB has
    that much gain margin by construction. ``dead_time_steps = (lo, hi)`` and ``sensor_delay_steps = (lo, hi)``
    add a whole number of samples, drawn uniformly from ``lo .. hi`` (both included), to the nominal actuator
    dead time (every flap of the copy the same number: the delay of the loop, not of one servo) and to the
    nominal accelerometer delay: the chains step in whole samples of the model's ``dt`` (the nominal delays are
    rounded to them), so a delay scatter is a number of samples, not a factor; ``lo`` may be negative down to
    minus the nominal delay. ``noise_scale = (lo, hi)`` (the sensor chain's) draws the accelerometer noise level
    as a factor in ``[lo, hi]`` of the nominal one. Zero spreads, ``(1, 1)`` / ``(0, 0)`` are no randomisation.
    """

    def __post_init__(self):
        for e in chain.scattered("relative"):
            if not 0.0 <= getattr(self, e.scatter.key) < 1.0:
                raise ValueError(f"{e.scatter.key} spread must lie in [0, 1), got {getattr(self, e.scatter.key)}")
        lo, hi = self.noise_scale
        if not 0.0 <= lo <= hi:
            raise ValueError(f"noise_scale must be 0 <= lo <= hi, got {self.noise_scale}")
        for e in chain.scattered("gain_db"):
            lo, hi = getattr(self, e.scatter.key)
            if not lo <= hi:
                raise ValueError(f"{e.scatter.key} must be lo <= hi, got {getattr(self, e.scatter.key)}")
        for name in _WHOLE_SAMPLES:
            lo, hi = getattr(self, name)
            if not (isinstance(lo, (int, np.integer)) and isinstance(hi, (int, np.integer)) and lo <= hi):
                raise ValueError(f"{name} must be whole samples lo <= hi, got {getattr(self, name)}")
            object.__setattr__(self, name, (int(lo), int(hi)))

    @classmethod
    def from_config(cls, spreads: ScatterConfig) -> "EffectScatter":
        """The spreads of the typed ``train.plant.scatter`` (:class:`~pipeline.settings.train.ScatterConfig`):
        floats for the relative spreads, tuples (of ints for whole samples) for the ranges."""
        def converted(name: str):
            raw = getattr(spreads, name)
            if isinstance(raw, (int, float)):
                return float(raw)
            return tuple((int if name in _WHOLE_SAMPLES else float)(v) for v in raw)
        return cls(**{f.name: converted(f.name) for f in dataclasses.fields(cls)})

    @property
    def actuators_vary(self) -> bool:
        """Whether the actuator chain's parameters are drawn per episode (a relative spread or a gain range;
        the dead time's range is :attr:`dead_time_varies`)."""
        return chain.actuator_scatter_active(self)

    @property
    def noise_varies(self) -> bool:
        return self.noise_scale != (1.0, 1.0)

    @property
    def dead_time_varies(self) -> bool:
        return self.dead_time_steps != (0, 0)

    @property
    def sensor_delay_varies(self) -> bool:
        return self.sensor_delay_steps != (0, 0)
