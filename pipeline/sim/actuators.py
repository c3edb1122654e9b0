"""The flap actuator chain: discrete-time nonlinear actuator blocks (paper Section 2.5, Table 1).

Two ways to run the same models:

- :class:`ActuatorBank` is stepped one controller sample at a time, vectorised over a leading run axis and a
  flap axis. This is what a closed loop with a neural network in it needs. A step is
  a handful of in-place numpy calls on ``(n_runs, n_flaps)`` arrays, with no Python loop over runs or flaps.
- :func:`pipeline.sim.actuator_records.simulate_actuators` runs a whole command history at once (open loop, e.g.
  the 10 kHz ground-test rig), through the compiled form of the same step (:mod:`pipeline.sim.compiled`).

Both give identical results (a test checks it).

Actuator chain (per flap), in this order::

    command --> dead time --> scaling --> first-order lag --> rate limit --> position limit --> backlash --> offset --> deflection
               (transport)   (gain)      (servo bandwidth)   (servo speed)  (servo stops)     (linkage play) (rigging)

Why this order: the dead time is a transport delay of the command (digital interface and servo electronics), so it
comes first; the scaling turns a command into a demanded deflection, so all later parameters are in deflection
units. The lag, rate limit and position limit describe the servo itself: it follows the demand with bandwidth
``1/tau``, cannot move faster than the rate limit and cannot pass its stops. The position limit acts on the
servo state (the rate limiter keeps the clipped value), so the servo does not wind up against the stop.
Backlash is the play in the linkage between servo and flap, so it acts last on the realised servo position: the
flap only moves when the servo pushes it, and the measured flap stops lie half a backlash width inside the servo
stops (``|deflection| <= position_limit - backlash/2``).

Every element is optional: ``None`` or ``0`` switches it off for all flaps (``0`` in a per-flap array switches
it off for that flap; for the two limits ``inf`` does too). With everything off, ``step(cmd)`` returns ``cmd``.

Discretisation: the lag is the exact zero-order-hold solution of ``tau * dy/dt + y = u`` over one sample,
``y[k] = a*y[k-1] + (1-a)*u[k]`` with ``a = exp(-dt/tau)``: ``u[k]`` is held over the interval ending at
sample ``k`` and the block returns the deflection reached at the end of it, so the lag adds no hidden sample of
delay (the dead time is the only delay). The dead time is rounded to whole samples.

Units: SI and radians throughout (deflections rad, rates rad/s, times s).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Sequence

import numpy as np

from pipeline.settings import ActuatorsConfig, group
from pipeline.settings.chain import CHAIN, SIGNAL_ORDER

ParamValue = float | np.ndarray | None

PARAMETER_NAMES = tuple(element.param for element in CHAIN)
"""The model parameters of :class:`ActuatorParams` (its other field is ``flaps``), from the chain's table
:data:`pipeline.settings.chain.CHAIN`."""


# ---- parameters ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ActuatorParams:
    """Parameters of the actuator chain, per flap (arrays of shape ``(n_flaps,)``) or shared (scalars).

    Attributes
    ----------
    time_constant_s : first-order lag time constant tau [s]; None/0 = no lag.
    dead_time_s : transport delay command -> motion [s]; None/0 = no delay.
    position_limit_rad : servo position limit, symmetric +/- [rad]; None/0/inf = unlimited.
    rate_limit_rads : servo rate limit, symmetric +/- [rad/s]; None/0/inf = unlimited.
    backlash_rad : total play width b of the linkage [rad]; None/0 = no backlash.
    scaling : realised deflection per commanded deflection [-]; default 1.
    offset_rad : zero offset of the flap, added to the deflection behind the backlash (rigging) [rad]; 0 = none.
    flaps : names of the flaps the arrays refer to, e.g. ``("flap1", ..., "flap4")``; None if unnamed.
    """

    time_constant_s: ParamValue = None
    dead_time_s: ParamValue = None
    position_limit_rad: ParamValue = None
    rate_limit_rads: ParamValue = None
    backlash_rad: ParamValue = None
    scaling: ParamValue = 1.0
    offset_rad: ParamValue = 0.0
    flaps: tuple[str, ...] | None = None

    @classmethod
    def from_config(cls, actuators_cfg: ActuatorsConfig, flaps: Sequence[str] | None = None) -> "ActuatorParams":
        """Nominal parameters from the typed ``actuators`` group (:class:`~pipeline.settings.ActuatorsConfig`, a
        typed node of it or a plain mapping checked by the schema; degrees there, radians here).

        ``flaps`` selects flaps by name (default: all flaps listed in the config); the nominal values are the
        same for every flap, and the scaling is 1 (Table 1 has none: the identified and the tunnel's truth
        parameters carry their own).
        """
        a = group(actuators_cfg, ActuatorsConfig, "actuators")
        names = tuple(flaps) if flaps is not None else tuple(a.flaps)
        nominal = {element.param: element.nominal_si(a) for element in CHAIN}  # SI; None = off
        return cls(**{name: None if value is None else np.full(len(names), float(value))
                      for name, value in nominal.items()}, flaps=names)

    def with_values(self, **changes: ParamValue) -> "ActuatorParams":
        """A copy with some parameters replaced (e.g. ``backlash_rad=None`` to switch backlash off)."""
        return replace(self, **changes)

    def per_flap(self, name: str, n_flaps: int) -> np.ndarray | None:
        """Parameter ``name`` broadcast to shape ``(n_flaps,)``, or None when it is off for every flap."""
        value = getattr(self, name)
        if value is None:
            return None
        array = np.broadcast_to(np.asarray(value, dtype=float), (n_flaps,)).copy()
        return array

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (lists for arrays), e.g. for JSON."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = np.asarray(value).tolist() if isinstance(value, np.ndarray) else value
        return out


# The record's fields are written out (they are its documentation); they must be the table's parameters, in
# its order: a row added to CHAIN without its field here fails at import, naming both.
if tuple(f.name for f in fields(ActuatorParams))[:-1] != PARAMETER_NAMES:
    raise TypeError(f"pipeline/sim/actuators.py: ActuatorParams fields {[f.name for f in fields(ActuatorParams)][:-1]}"
                    f" differ from the parameters of pipeline.settings.chain.CHAIN {list(PARAMETER_NAMES)}")


# ---- pure single-block functions ----------------------------------------------------------------------------


def delay_in_samples(dead_time_s: ParamValue, dt: float, n: int) -> np.ndarray:
    """Transport delays rounded to whole samples, shape ``(n,)`` (0 where off)."""
    if dead_time_s is None:
        return np.zeros(n, dtype=int)
    delay = np.broadcast_to(np.asarray(dead_time_s, dtype=float), (n,))
    if np.any(delay < 0) or not np.all(np.isfinite(delay)):
        raise ValueError(f"dead time must be finite and >= 0, got {delay}")
    return np.rint(delay / dt).astype(int)


def lag_pole(time_constant_s: ParamValue, dt: float, n: int) -> np.ndarray:
    """Discrete pole ``a = exp(-dt/tau)`` of the ZOH first-order lag, shape ``(n,)``; 0 (pass-through) where off.

    The closed form of ``cont2discrete`` for the scalar lag (equal within 1e-15, test), vectorised over flaps and
    Monte-Carlo runs, and the input gain ``1 - a`` keeps the unit static gain exact.
    """
    if time_constant_s is None:
        return np.zeros(n)
    tau = np.broadcast_to(np.asarray(time_constant_s, dtype=float), (n,))
    if np.any(tau < 0) or not np.all(np.isfinite(tau)):
        raise ValueError(f"time constant must be finite and >= 0, got {tau}")
    with np.errstate(divide="ignore"):
        return np.where(tau > 0, np.exp(-dt / np.where(tau > 0, tau, 1.0)), 0.0)


def limit_or_inf(limit: ParamValue, n: int) -> np.ndarray:
    """A symmetric limit as an array of shape ``(n,)``, with ``inf`` where it is off (None or 0)."""
    if limit is None:
        return np.full(n, np.inf)
    value = np.broadcast_to(np.asarray(limit, dtype=float), (n,))
    if np.any(value < 0) or np.any(np.isnan(value)):
        raise ValueError(f"limits must be >= 0, got {value}")
    return np.where(value > 0, value, np.inf)


def half_backlash(backlash: ParamValue, n: int) -> np.ndarray:
    """Half of the play width, shape ``(n,)``; 0 where off."""
    if backlash is None:
        return np.zeros(n)
    value = np.broadcast_to(np.asarray(backlash, dtype=float), (n,))
    if np.any(value < 0) or not np.all(np.isfinite(value)):
        raise ValueError(f"backlash must be finite and >= 0, got {value}")
    return 0.5 * value


def backlash_describing_function(amplitude: np.ndarray, width: float, n_points: int = 4096) -> np.ndarray:
    """First-harmonic gain (complex) of backlash of total ``width`` driven by ``amplitude * sin(wt)``.

    Used by the FRF fit: in steady state the backlash sees a pure sinusoid, and its fundamental is the input
    phasor times this factor (magnitude < 1, phase lag). Zero where the amplitude does not exceed half the width.
    ``amplitude``: any shape [rad]; returns the same shape.
    """
    amplitude = np.asarray(amplitude, dtype=float)
    half = 0.5 * width
    theta = (np.arange(n_points) + 0.5) * (2.0 * np.pi / n_points) - 0.5 * np.pi  # starts at the trough
    a = amplitude[..., None]
    u = a * np.sin(theta)
    rising = theta < 0.5 * np.pi
    # steady state: rising half holds at the trough value until pushed, falling half holds at the peak value
    y = np.where(rising, np.maximum(-a + half, u - half), np.minimum(a - half, u + half))
    y = np.where(a > half, y, 0.0)
    in_phase = 2.0 / n_points * np.sum(y * np.sin(theta), axis=-1)
    quadrature = 2.0 / n_points * np.sum(y * np.cos(theta), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        gain = (in_phase + 1j * quadrature) / amplitude
    return np.where(amplitude > half, gain, 0.0)


# ---- stepped banks ------------------------------------------------------------------------------------------

STEP_PARAMETERS = tuple(name for element in SIGNAL_ORDER for name in (element.step_flag, *element.step_values))
"""What :meth:`ActuatorBank.step_parameters` returns, block by block in signal order (the table's ``step_flag``
and ``step_values``): the bank keeps each as the attribute ``_<name>``, the compiled table as a field."""


def _copied(value: Any) -> Any:
    """A step parameter as plain data: flags as ``bool``, counts as ``int``, arrays as independent copies."""
    if isinstance(value, np.ndarray):
        return value.copy()
    return bool(value) if isinstance(value, (bool, np.bool_)) else int(value)



class ActuatorBank:
    """Nonlinear actuators of ``n_flaps`` flaps in ``n_runs`` parallel runs, stepped once per sample ``dt``.

    ``step(cmd)`` takes commands ``(n_runs, n_flaps)`` [rad] and returns the realised deflections
    ``(n_runs, n_flaps)`` [rad] at the end of the sample (see the module docstring for the chain). The rate limit
    may be changed between steps, per flap, through the ``rate_limit_rads`` property (e.g. to inject a reduced
    rate limit on one flap mid-run).
    """

    compiled_form = "actuator_bank"

    def __init__(self, params: ActuatorParams, dt: float, n_runs: int, n_flaps: int,
                 max_delay_samples: int | None = None):
        """``max_delay_samples``: room in the dead-time buffer for per-run dead times up to that many samples
        (:meth:`vary_runs`); None = the nominal dead times only."""
        if dt <= 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.params = params
        self.dt = float(dt)
        self.n_runs = int(n_runs)
        self.n_flaps = int(n_flaps)
        n = self.n_flaps

        self._delays = delay_in_samples(params.dead_time_s, dt, n)
        self._use_delay = bool(np.any(self._delays > 0))
        self._uniform_delay = bool(np.all(self._delays == self._delays[0]))
        self._common_delay = int(self._delays[0])
        reserve = 0 if max_delay_samples is None else int(max_delay_samples)
        if reserve < 0:
            raise ValueError(f"max_delay_samples must be >= 0, got {max_delay_samples}")
        self._buffer_length = max(int(self._delays.max()), reserve) + 1
        self._flap_index = np.arange(n)

        scaling = params.per_flap("scaling", n)
        self._use_scaling = scaling is not None and not np.all(scaling == 1.0)
        self._scaling = scaling if scaling is not None else np.ones(n)

        self._pole = lag_pole(params.time_constant_s, dt, n)
        self._use_lag = bool(np.any(self._pole > 0))
        self._lag_gain = (1.0 - self._pole) * self._scaling

        self._position_limit = limit_or_inf(params.position_limit_rad, n)
        self._use_position_limit = bool(np.any(np.isfinite(self._position_limit)))
        self._negative_position_limit = -self._position_limit

        self._half_backlash = half_backlash(params.backlash_rad, n)
        self._use_backlash = bool(np.any(self._half_backlash > 0))

        offset = params.per_flap("offset_rad", n)
        self._offset = np.zeros(n) if offset is None else offset
        self._use_offset = bool(np.any(self._offset != 0.0))

        self.rate_limit_rads = limit_or_inf(params.rate_limit_rads, n)
        self.reset()

    # The rate limit is settable mid-run: the step uses the per-sample maximum change derived from it.
    @property
    def rate_limit_rads(self) -> np.ndarray:
        """Per-flap rate limit [rad/s], shape ``(n_flaps,)``; ``inf`` = unlimited. Assign to change it."""
        return self._rate_limit.copy()

    @rate_limit_rads.setter
    def rate_limit_rads(self, value: ParamValue) -> None:
        self._rate_limit = limit_or_inf(value, self.n_flaps)
        self._max_step = self._rate_limit * self.dt
        self._negative_max_step = -self._max_step
        self._use_rate_limit = bool(np.any(np.isfinite(self._max_step)))

    def set_flap_rate_limit(self, flap: int, rate_limit_rads: float | None) -> None:
        """Change the rate limit of flap number ``flap`` (0-based column) only; None = unlimited."""
        rates = self._rate_limit.copy()
        rates[flap] = np.inf if rate_limit_rads is None else rate_limit_rads
        self.rate_limit_rads = rates

    def step_parameters(self) -> dict[str, Any]:
        """What :meth:`step` uses now, for a compiled copy of it (:mod:`pipeline.sim.compiled`).

        Per-flap arrays (n_flaps,): ``delays`` [samples, int], ``pole`` (lag ``a``), ``lag_gain`` (``(1-a)``
        times the scaling), ``scaling``, ``max_step`` (rate limit times dt [rad], inf = off), ``position_limit``
        [rad, inf = off], ``half_backlash`` [rad]; the switches ``use_delay``, ``use_lag``, ``use_scaling``,
        ``use_rate_limit``, ``use_position_limit``, ``use_backlash`` (bool) and ``buffer_length`` (int, dead-time
        ring buffer); the keys are :data:`STEP_PARAMETERS`. Copies: changing them does not change the bank.
        """
        if self.varies_by_run:
            raise ValueError("a bank with per-run parameters (vary_runs) has no compiled form")
        return {name: _copied(getattr(self, "_" + name)) for name in STEP_PARAMETERS}

    def reset(self, n_runs: int | None = None) -> None:
        """All actuators at rest at zero deflection (optionally with a new number of runs)."""
        if n_runs is not None:
            self.n_runs = int(n_runs)
        shape = (self.n_runs, self.n_flaps)
        self._buffer = np.zeros((self._buffer_length,) + shape)
        self._write = 0
        self._lag_state = np.zeros(shape)
        self._servo_state = np.zeros(shape)  # rate-limited, position-limited servo position
        self._flap_state = np.zeros(shape)  # flap position behind the backlash
        self._change = np.empty(shape)  # scratch arrays, so that a step allocates only its result
        self._limited = np.empty(shape)

    VARIABLE_PER_RUN = tuple(element.param for element in CHAIN if element.per_run)
    """Parameters :meth:`vary_runs` can set run by run (the others stay per flap; the table's ``per_run``)."""

    @property
    def varies_by_run(self) -> bool:
        """True once :meth:`vary_runs` gave some runs their own parameters (the compiled engine then declines)."""
        return self._pole.ndim == 2

    @property
    def delay_samples(self) -> np.ndarray:
        """Dead time in whole samples: (n_flaps,), or (n_runs, n_flaps) once runs have their own (a copy)."""
        return self._delays.copy()

    def vary_runs(self, runs: np.ndarray, **values: np.ndarray) -> None:
        """Give the runs ``runs`` (index array) their own values of the :attr:`VARIABLE_PER_RUN` parameters.

        Each value is an array ``(len(runs), n_flaps)`` in the parameter's units (``time_constant_s`` [s],
        ``rate_limit_rads`` [rad/s], ``backlash_rad`` [rad, full width], ``dead_time_s`` [s], rounded to whole
        samples as the nominal one) -- e.g. a training episode's draw within the identification scatter (domain
        randomisation). Effects that are off for the bank stay off: a rate limit cannot be switched on run by
        run, only changed, and a dead time only where the parameters have one (``dead_time_s`` not None; a
        nominal one that rounds to 0 samples may grow). A dead time longer than the buffer's room
        (``max_delay_samples``) is a ValueError. The runs' states are kept (a run's commands already in the
        buffer are read at its new delay).
        """
        unknown = set(values) - set(self.VARIABLE_PER_RUN)
        if unknown:
            raise ValueError(f"vary_runs takes {self.VARIABLE_PER_RUN}, got {sorted(unknown)}")
        shape = (self.n_runs, self.n_flaps)
        per_run = lambda a: a if a.ndim == 2 else np.broadcast_to(a, shape).copy()  # noqa: E731
        if "scaling" in values:
            self._scaling = per_run(self._scaling)
            self._scaling[runs] = np.asarray(values["scaling"], float)
            self._use_scaling = True
        if "time_constant_s" in values and self._use_lag:
            self._pole = per_run(self._pole)
            tau = np.asarray(values["time_constant_s"], float)
            self._pole[runs] = lag_pole(tau.ravel(), self.dt, tau.size).reshape(tau.shape)
        if "time_constant_s" in values or "scaling" in values:
            self._lag_gain = (1.0 - self._pole) * self._scaling
        if "rate_limit_rads" in values and self._use_rate_limit:
            self._max_step = per_run(self._max_step)
            self._max_step[runs] = np.where(np.isfinite(self._max_step[runs]),
                                            np.asarray(values["rate_limit_rads"], float) * self.dt, np.inf)
            self._negative_max_step = -self._max_step
        if "backlash_rad" in values and self._use_backlash:
            self._half_backlash = per_run(self._half_backlash)
            self._half_backlash[runs] = np.where(self._half_backlash[runs] > 0,
                                                 0.5 * np.asarray(values["backlash_rad"], float), 0.0)
        if "dead_time_s" in values and self.params.dead_time_s is not None:
            delay = np.asarray(values["dead_time_s"], float)
            samples = delay_in_samples(delay.ravel(), self.dt, delay.size).reshape(delay.shape)
            if np.any(samples > self._buffer_length - 1):
                raise ValueError(f"dead time of {samples.max()} samples exceeds the buffer's room of "
                                 f"{self._buffer_length - 1} (ActuatorBank max_delay_samples)")
            self._delays = per_run(self._delays)
            self._delays[runs] = samples
            self._use_delay = True
            self._run_index = np.arange(self.n_runs)[:, None]
        if "offset_rad" in values and self._use_offset:
            self._offset = per_run(self._offset)
            self._offset[runs] = np.asarray(values["offset_rad"], float)
        if self._pole.ndim == 1 and (self._max_step.ndim == 2 or self._half_backlash.ndim == 2
                                     or self._offset.ndim == 2
                                     or self._scaling.ndim == 2 or self._delays.ndim == 2):
            self._pole = per_run(self._pole)  # one flag (varies_by_run) for "some parameter is per run"

    def clear_runs(self, runs: np.ndarray) -> None:
        """Put the actuators of some runs (index array) back at rest at zero deflection; the others go on.

        For batched training, where each copy's episode ends at its own time.
        """
        self._buffer[:, runs] = 0.0
        self._lag_state[runs] = 0.0
        self._servo_state[runs] = 0.0
        self._flap_state[runs] = 0.0

    def step(self, cmd: np.ndarray) -> np.ndarray:
        """Advance one sample: commands ``(n_runs, n_flaps)`` [rad] -> deflections ``(n_runs, n_flaps)`` [rad].

        ``cmd`` must be a float array of that shape (it is not converted, to keep the step cheap).
        """
        x = cmd
        if self._use_delay:
            self._buffer[self._write] = x
            if self._delays.ndim == 2:   # per-run dead times (vary_runs)
                read = (self._write - self._delays) % self._buffer_length
                x = self._buffer[read, self._run_index, self._flap_index]
            elif self._uniform_delay:
                x = self._buffer[(self._write - self._common_delay) % self._buffer_length]
            else:
                read = (self._write - self._delays) % self._buffer_length
                x = self._buffer[read, :, self._flap_index].T
            self._write = (self._write + 1) % self._buffer_length
        if self._use_lag:
            # y <- a*y + (1-a)*s*u, with the scaling folded into the lag's input gain
            self._lag_state *= self._pole
            self._lag_state += self._lag_gain * x
            x = self._lag_state
        elif self._use_scaling:
            x = x * self._scaling
        if self._use_rate_limit:
            change = np.subtract(x, self._servo_state, out=self._change)
            np.minimum(change, self._max_step, out=change)
            np.maximum(change, self._negative_max_step, out=change)
            self._servo_state += change
            if self._use_position_limit:
                np.minimum(self._servo_state, self._position_limit, out=self._servo_state)
                np.maximum(self._servo_state, self._negative_position_limit, out=self._servo_state)
            x = self._servo_state
        elif self._use_position_limit:
            x = np.minimum(x, self._position_limit, out=self._limited)
            np.maximum(x, self._negative_position_limit, out=x)
        if self._use_backlash:
            # the flap stays where it is unless the servo pushes it against one side of the play
            edge = np.subtract(x, self._half_backlash, out=self._change)
            np.maximum(self._flap_state, edge, out=self._flap_state)
            edge = np.add(x, self._half_backlash, out=self._change)
            np.minimum(self._flap_state, edge, out=self._flap_state)
            x = self._flap_state
        if self._use_offset:
            x = x + self._offset  # the flap's zero lies off the servo's by the rigging offset
        return np.array(x, copy=True)
