"""The implementation-aware plant: the linear ASE model plus the nonlinear actuator and sensor chains (paper
Sec. 2.5, Table 1) -- the one plant value of training and verification.

:class:`ImplementationPlant` holds what is needed to build fresh actuator and sensor banks for a batch of runs
(:meth:`~ImplementationPlant.actuator_bank`, :meth:`~ImplementationPlant.sensor_bank`; every bank of the
project is built there), and :meth:`ImplementationPlant.simulate` runs :func:`pipeline.sim.engine.simulate`
with them. With ``nonlinear=False`` it is the linear plant (model actuators, ideal sensors). Verification, the
virtual tunnel, the comparison and the training checkpoints build their plants with
:func:`build_verification_plant`; the training environment steps one built by
:func:`pipeline.control.training.training_plant` (the same type, with its scatter and the training-only flap
measurement delay).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from pipeline.sim.actuators import ActuatorBank, ActuatorParams
from pipeline.sim.identified_file import read_identified_params
from pipeline.sim.scatter import EffectScatter
from pipeline.sim.sensors import SensorBank
from pipeline.io.ase_model import ASEModel, FLAP_NAMES
from pipeline.io.errors import MissingInputError
from pipeline.sim.engine import measured_accelerometers, simulate
from pipeline.sim.schedule import schedule_array
from pipeline.sim.implementation_loop import LinearChain, implementation_loop_model
from pipeline.settings import ActuatorsConfig, VerifyConfig


_LOOP_MODELS: dict = {}
"""(id(model), chain key) -> (weak reference to the model, its implementation-loop model)."""


@dataclass
class ImplementationPlant:
    """The nonlinear blocks around the linear ASE model, as one value (training and verification alike).

    ``actuators``: parameters of the flap actuators (all four flaps for verification, the active flaps in the
    task's order for training; some effects may be switched off with :meth:`ActuatorParams.with_values`);
    None = the ASE model's own first-order actuators. ``sensor_delay_s`` [s] and ``sensor_noise_ms2``
    [m/s^2, 1 sigma] of the accelerometers; ``seed`` seeds the noise of :meth:`simulate` (each simulation draws
    a new stream from one generator, so runs are reproducible and independent; the training simulator seeds its
    own). ``nonlinear=False``: the linear plant, every block off. ``source``: where the actuator parameters come
    from (``identified``, ``table1``, ``linear``), for provenance.

    Training only: ``scatter``, the domain randomisation of the blocks (:class:`~pipeline.sim.scatter.
    EffectScatter`; drawn per episode by the training simulator), and ``flap_measurement_delay_s`` [s], a pure
    delay of the observed flap deflections (where the actuator dead time is moved behind every sensor).
    """

    actuators: ActuatorParams | None = None
    sensor_delay_s: float = 0.0
    sensor_noise_ms2: float = 0.0
    seed: int = 0
    nonlinear: bool = True
    source: str = "table1"
    scatter: EffectScatter = EffectScatter()
    flap_measurement_delay_s: float = 0.0
    _rng: np.random.Generator = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        self._rng = np.random.default_rng(self.seed)

    @classmethod
    def linear_model(cls, seed: int = 0) -> "ImplementationPlant":
        """The linear plant: the ASE model's own actuators, ideal sensors (the paper's training plant)."""
        return cls(actuators=None, seed=seed, nonlinear=False, source="linear")

    @property
    def uses_sensor_chain(self) -> bool:
        """True when the accelerometers have a delay or noise (a sensor bank is stepped)."""
        return self.nonlinear and (self.sensor_delay_s > 0.0 or self.sensor_noise_ms2 > 0.0)

    def actuator_bank(self, dt: float, n_runs: int, n_flaps: int,
                      max_delay_samples: int | None = None) -> ActuatorBank | None:
        """Fresh actuator chains of ``n_flaps`` flaps in ``n_runs`` runs at sample time ``dt`` [s], at rest; None
        when the plant keeps the model's own actuators. ``max_delay_samples``: see :class:`ActuatorBank`."""
        if not self.nonlinear or self.actuators is None:
            return None
        return ActuatorBank(self.actuators, dt, n_runs, n_flaps, max_delay_samples=max_delay_samples)

    def sensor_bank(self, dt: float, n_runs: int, n_sensors: int, rng: np.random.Generator,
                    max_delay_samples: int | None = None,
                    stream_rows: tuple[int, np.ndarray] | None = None) -> SensorBank:
        """Fresh accelerometer chains (this plant's delay and noise) of ``n_sensors`` signals in ``n_runs`` runs,
        drawing their noise from ``rng``; ``max_delay_samples`` and ``stream_rows``: see :class:`SensorBank`."""
        return SensorBank(self.sensor_delay_s, self.sensor_noise_ms2, dt, n_runs, n_sensors, rng=rng,
                          max_delay_samples=max_delay_samples, stream_rows=stream_rows)

    def flap_measurement_bank(self, dt: float, n_runs: int, n_flaps: int) -> SensorBank | None:
        """The noise-free delay line of the observed flap deflections (``flap_measurement_delay_s``); None
        without that delay."""
        if not self.nonlinear or self.flap_measurement_delay_s <= 0.0:
            return None
        return SensorBank(self.flap_measurement_delay_s, 0.0, dt, n_runs, n_flaps, rng=np.random.default_rng(0))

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
        return ImplementationPlant.linear_model(self.seed)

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
        actuators = self.actuator_bank(model.dt, n_runs, len(FLAP_NAMES))
        sensors = None
        if self.nonlinear:
            accelerometers = measured_accelerometers([c for c in listed if c is not None])
            if accelerometers:
                sensors = self.sensor_bank(model.dt, n_runs, len(accelerometers), self._rng.spawn(1)[0],
                                           stream_rows=stream_rows)
        return simulate(model, controllers, gust, outputs=outputs, actuators=actuators, sensors=sensors,
                        schedule=schedule, actuator_events=actuator_events, gust_memo=gust_memo)


def build_verification_plant(verify: VerifyConfig, actuators: ActuatorsConfig, seed: int,
                             identified_path: str | Path | None) -> ImplementationPlant:
    """The plant of the ``verify`` stage from the typed ``verify`` and ``actuators`` groups
    (:class:`~pipeline.settings.VerifyConfig`, :class:`~pipeline.settings.ActuatorsConfig`) and the run's
    ``seed``: identified actuators (file ``identified_path``) if ``verify.actuator_source`` is ``identified``,
    the Table 1 values of ``actuators`` if ``table1`` (the schema allows only these two); the accelerometer noise
    only if ``verify.sensor_noise``."""
    source = verify.actuator_source
    if source == "identified":
        params = identified_actuators(identified_path, FLAP_NAMES, "verify.actuator_source")
    else:
        params = ActuatorParams.from_config(actuators, FLAP_NAMES)
    return ImplementationPlant(actuators=params, sensor_delay_s=float(actuators.sensor_delay_s),
                               sensor_noise_ms2=float(actuators.sensor_noise_ms2) * bool(verify.sensor_noise),
                               seed=int(seed), source=source)


def identified_actuators(path: str | Path | None, flaps: Sequence[str], source_key: str) -> ActuatorParams:
    """The identify stage's actuator parameters of ``flaps`` from its file ``path``; a missing file is a
    :class:`~pipeline.io.errors.MissingInputError` naming the file and the setting ``source_key`` that asks for
    it (e.g. ``verify.actuator_source``), the same for every stage."""
    if path is None or not Path(path).exists():
        raise MissingInputError(str(path), "(file)", f"identified actuator parameters from the identify stage "
                                f"(or set {source_key}=table1)", "no such file")
    return read_identified_params(path, flaps)
