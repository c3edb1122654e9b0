"""The implementation-aware plant: the linear ASE model plus the nonlinear actuator and sensor chains (paper
Sec. 2.5, Table 1).

:class:`ImplementationPlant` holds what is needed to build fresh actuator and sensor banks for a batch of runs,
and :meth:`ImplementationPlant.simulate` runs :func:`pipeline.sim.engine.simulate` with them. With
``nonlinear=False`` it is the linear plant (model actuators, ideal sensors). Verification, the virtual tunnel,
the comparison and the training checkpoints all build their plants from it.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from pipeline.sim.actuators import ActuatorBank, ActuatorParams
from pipeline.sim.identified_file import read_identified_params
from pipeline.sim.sensors import SensorBank
from pipeline.io.ase_model import ASEModel, FLAP_NAMES
from pipeline.io.errors import InputError, MissingInputError
from pipeline.sim.engine import measured_accelerometers, simulate
from pipeline.sim.schedule import schedule_array
from pipeline.sim.implementation_loop import LinearChain, implementation_loop_model
from pipeline.settings import ActuatorsConfig, VerifyConfig, group


_LOOP_MODELS: dict = {}
"""(id(model), chain key) -> (weak reference to the model, its implementation-loop model)."""


@dataclass
class ImplementationPlant:
    """Nonlinear blocks of the implementation-aware plant.

    ``actuators``: parameters of the four flap actuators; ``sensor_delay_s`` [s] and ``sensor_noise_ms2``
    [m/s^2, 1 sigma] of the accelerometers; ``seed`` seeds the noise (each simulation draws a new stream from
    one generator, so runs are reproducible and independent).
    """

    actuators: ActuatorParams | None
    sensor_delay_s: float = 0.0
    sensor_noise_ms2: float = 0.0
    seed: int = 0
    nonlinear: bool = True
    source: str = "table1"
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        self._rng = np.random.default_rng(self.seed)

    def linear_chain(self, dt: float) -> LinearChain | None:
        """The linear parts of this plant's chains at sample time ``dt`` [s] (dead time, lag, scaling, sensor
        delay); None for the linear plant (the model's own actuators, ideal sensors)."""
        return LinearChain.of(self.actuators, self.sensor_delay_s, dt) if self.nonlinear else None

    def loop_model(self, model: ASEModel):
        """The linear implementation loop around ``model``: the model with every linear part of this plant's
        chains (:func:`~pipeline.sim.implementation_loop.implementation_loop_model`); the model itself for the
        linear plant, whose loop is the model's. What every linear analysis of a deployed controller reads.

        Kept per model and chain for the model's lifetime, shared by every plant with the same chain (checkpoint
        gates analyse the same models many times with fresh plants, and the analysis caches frequency responses
        per model object)."""
        chain = self.linear_chain(model.dt)
        if chain is None:
            return model
        key = (id(model), chain.key())
        entry = _LOOP_MODELS.get(key)
        if entry is None or entry[0]() is not model:
            entry = (weakref.ref(model), implementation_loop_model(model, chain))
            _LOOP_MODELS[key] = entry
            weakref.finalize(model, _LOOP_MODELS.pop, key, None)
        return entry[1]

    def linear(self) -> "ImplementationPlant":
        """The same plant with every nonlinear block off (the training plant)."""
        return ImplementationPlant(actuators=None, seed=self.seed, nonlinear=False, source="linear")

    def describe(self) -> dict:
        """Provenance of the blocks, for dataset attributes."""
        if not self.nonlinear:
            return {"plant": "linear ASE model (model actuators, ideal sensors)"}
        return {"plant": "linear ASE model + nonlinear actuators and sensors", "actuator_source": self.source,
                "actuator_params": self.actuators.as_dict(), "sensor_delay_s": self.sensor_delay_s,
                "sensor_noise_ms2": self.sensor_noise_ms2}

    def simulate(self, model: ASEModel, controllers, gust: np.ndarray, outputs: Sequence[str], schedule=None,
                 actuator_events=(), runs: Sequence[int] | None = None, gust_memo: dict | None = None):
        """Run a batch of (closed) loops with fresh banks; see :func:`~pipeline.sim.engine.simulate`.

        ``runs``: simulate only these rows (indices) of the batch ``gust`` (n_runs, n_t) and ``schedule``, each
        with the sensor noise it has in the whole batch (the generator advances as for the whole batch): the
        result is those runs of the whole batch's. ``gust_memo``: see :func:`~pipeline.sim.engine.simulate`."""
        gust = np.atleast_2d(gust)
        n_runs = gust.shape[0]
        listed = controllers if isinstance(controllers, (list, tuple)) else [controllers]
        stream_rows = None
        if runs is not None:
            rows = np.asarray(runs, dtype=int).reshape(-1)
            n_controllers = len([c for c in listed if c is not None])
            schedule = schedule_array(schedule, n_controllers, n_runs, gust.shape[1])[rows]
            gust, stream_rows, n_runs = gust[rows], (n_runs, rows), rows.size
        actuators = sensors = None
        if self.nonlinear:
            actuators = ActuatorBank(self.actuators, model.dt, n_runs, len(FLAP_NAMES))
            accelerometers = measured_accelerometers([c for c in listed if c is not None])
            if accelerometers:
                sensors = SensorBank(self.sensor_delay_s, self.sensor_noise_ms2, model.dt, n_runs,
                                     len(accelerometers), rng=self._rng.spawn(1)[0], stream_rows=stream_rows)
        return simulate(model, controllers, gust, outputs=outputs, actuators=actuators, sensors=sensors,
                        schedule=schedule, actuator_events=actuator_events, gust_memo=gust_memo)


def verification_plant(cfg, identified_path: str | Path | None) -> ImplementationPlant:
    """:func:`build_verification_plant` from the ``verify``, ``actuators`` and ``seed`` of a composed config
    (kept for the callers not converted yet: ``control/training.py``, ``benchmarks/static_gain_setup.py``)."""
    return build_verification_plant(group(cfg.verify, VerifyConfig, "verify"),
                                    group(cfg.actuators, ActuatorsConfig, "actuators"), int(cfg.seed), identified_path)


def build_verification_plant(verify: VerifyConfig, actuators: ActuatorsConfig, seed: int,
                             identified_path: str | Path | None) -> ImplementationPlant:
    """The plant of the ``verify`` stage from the typed ``verify`` and ``actuators`` groups
    (:class:`~pipeline.settings.VerifyConfig`, :class:`~pipeline.settings.ActuatorsConfig`) and the run's
    ``seed``: identified actuators (file ``identified_path``) if ``verify.actuator_source`` is ``identified``,
    the Table 1 values of ``actuators`` if ``table1`` (the schema allows only these two); the accelerometer noise
    only if ``verify.sensor_noise``."""
    source = verify.actuator_source
    if source == "identified":
        if identified_path is None or not Path(identified_path).exists():
            raise MissingInputError(identified_path, "(file)", "identified actuator parameters from the identify stage "
                             "(or set verify.actuator_source=table1)", "no such file")
        params = read_identified_params(identified_path, FLAP_NAMES)
    else:
        params = ActuatorParams.from_config(actuators, FLAP_NAMES)
    return ImplementationPlant(actuators=params, sensor_delay_s=float(actuators.sensor_delay_s),
                               sensor_noise_ms2=float(actuators.sensor_noise_ms2) * bool(verify.sensor_noise),
                               seed=int(seed), source=source)
