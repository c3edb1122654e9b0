"""Identification of the actuator model from ground tests (pure functions; paper Section 2.5, Fig. 2).

Per flap, in this order (each test is analysed with the model parts the earlier tests identified):

1. static staircase -> deflection scaling and zero offset (linear fit of the settled levels, with an offset of
   -/+ b/2 for levels reached moving up/down), the saturation plateaus (position limits), a first backlash
   estimate, and the Hall-sensor gain against the laser;
2. FRF sine dwells -> first-order time constant tau and delay, by complex least squares of the measured first
   harmonic ratio against ``scaling * e^{-jwT} * N(a) / (1 + jw tau)``, where ``N`` is the backlash's describing
   function at the amplitude ``a`` the backlash sees (the FRF amplitude is chosen below the rate limit, so rate
   limiting does not enter);
3. steps -> dead time (onset of the rate-limited ramp, extrapolated to the pre-step level) and rate limit
   (slope of that ramp) from the steps large enough to hit the rate limit;
4. cyclic test -> backlash: the measured deflection is compared with the identified linear chain (delay, scaling,
   lag) driven by the command; on the engaged parts of the loop the flap trails by +/- b/2, so the loop width is b.

Steps 2 and 4 depend on each other (the FRF needs b, the cyclic analysis needs tau); they are iterated.
Angles rad, times s, frequencies Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from pipeline.sim.actuator_records import simulate_actuators
from pipeline.sim.actuators import ActuatorParams, backlash_describing_function
from pipeline.actuators.rig_format import RigRecord, RigTest
from pipeline.io.errors import InputError
from pipeline.settings.actuators import IdentifyConfig, IdentifyStepConfig


# ---- static calibration -------------------------------------------------------------------------------------


@dataclass
class StaticFit:
    scaling: float
    offset_rad: float
    backlash_rad: float
    upper_plateau_rad: float
    lower_plateau_rad: float
    hall_gain: float
    hall_offset_rad: float
    levels: dict[str, np.ndarray]  # command, laser, hall, direction, linear (bool), fitted — per held level

    @property
    def position_limit_rad(self) -> float:
        """Servo position limit: the flap plateaus lie half a backlash inside it (see blocks module)."""
        return 0.5 * (self.upper_plateau_rad - self.lower_plateau_rad) + 0.5 * self.backlash_rad


def held_levels(test: RigTest, deflection: np.ndarray, jump_threshold: float, settled_fraction: float
                ) -> dict[str, np.ndarray]:
    """Settled values of each held command level: command, deflection, hall, and the approach direction."""
    jumps = np.flatnonzero(np.abs(np.diff(test.command)) > jump_threshold) + 1
    bounds = np.concatenate([[0], jumps, [test.command.size]])
    command, measured, hall = [], [], []
    for start, stop in zip(bounds[:-1], bounds[1:]):
        settled = slice(stop - max(1, int((stop - start) * settled_fraction)), stop)
        command.append(np.mean(test.command[start:stop]))
        measured.append(np.mean(deflection[settled]))
        hall.append(np.mean(test.hall[settled]))
    command = np.array(command)
    direction = np.sign(np.diff(command, prepend=command[0]))
    return {"command": command, "deflection": np.array(measured), "hall": np.array(hall), "direction": direction}


def fit_static(levels: dict[str, np.ndarray], tolerance: float, source: str) -> StaticFit:
    """Scaling, offset, backlash and plateaus from settled levels (see module docstring, step 1)."""
    c, y, d = levels["command"], levels["deflection"], levels["direction"]
    moving = d != 0
    linear = moving & (np.abs(c) <= 0.5 * np.abs(c).max())
    upper = lower = None
    for _ in range(3):
        if np.count_nonzero(linear & (d > 0)) < 2 or np.count_nonzero(linear & (d < 0)) < 2:
            raise InputError(source, "static", "at least two unsaturated levels on the up and the down branch",
                             f"{np.count_nonzero(linear & (d > 0))} up, {np.count_nonzero(linear & (d < 0))} down")
        design = np.column_stack([c, np.ones_like(c), -d])
        (scaling, offset, half_play), *_ = np.linalg.lstsq(design[linear], y[linear], rcond=None)
        fitted = design @ np.array([scaling, offset, half_play])
        residual = y - fitted
        saturated_up = (c > 0) & (residual < -tolerance)
        saturated_down = (c < 0) & (residual > tolerance)
        if not saturated_up.any() or not saturated_down.any():
            raise InputError(source, "static", "a staircase that reaches both position limits",
                             f"no saturated level {'above' if not saturated_up.any() else 'below'} zero")
        upper, lower = float(np.median(y[saturated_up])), float(np.median(y[saturated_down]))
        linear = moving & (fitted < upper - tolerance) & (fitted > lower + tolerance)
    hall_design = np.column_stack([y, np.ones_like(y)])
    (hall_gain, hall_offset), *_ = np.linalg.lstsq(hall_design, levels["hall"], rcond=None)
    fitted = np.clip(np.column_stack([c, np.ones_like(c), -d]) @ np.array([scaling, offset, half_play]),
                     lower, upper)
    return StaticFit(float(scaling), float(offset), float(2 * half_play), upper, lower, float(hall_gain),
                     float(hall_offset), dict(levels, linear=linear, fitted=fitted))


# ---- frequency response ---------------------------------------------------------------------------------------


def first_harmonic(time: np.ndarray, signal: np.ndarray, frequency_hz: float) -> complex:
    """Complex amplitude of the ``frequency_hz`` component of ``signal`` (window = whole periods)."""
    return complex(2.0 * np.mean(signal * np.exp(-2j * np.pi * frequency_hz * time)))


def measured_frf(test: RigTest, deflection: np.ndarray) -> dict[str, np.ndarray]:
    """First-harmonic ratio deflection/command per dwell: frequency_hz, response (complex), command amplitude."""
    response, amplitude = [], []
    for frequency, start, stop in zip(test.dwells["frequency_hz"], test.dwells["start_s"], test.dwells["stop_s"]):
        window = (test.time >= start - 1e-9) & (test.time < stop - 1e-9)
        command = first_harmonic(test.time[window], test.command[window], frequency)
        response.append(first_harmonic(test.time[window], deflection[window], frequency) / command)
        amplitude.append(abs(command))
    return {"frequency_hz": test.dwells["frequency_hz"], "response": np.array(response),
            "command_amplitude": np.array(amplitude)}


def frf_model(frequency_hz: np.ndarray, command_amplitude: np.ndarray, time_constant_s: float, delay_s: float,
              scaling: float, backlash_rad: float) -> np.ndarray:
    """First-harmonic response of delay -> scaling -> lag -> backlash to sines of the given amplitudes.

    Written out rather than through ``scipy.signal.freqs``: the delay enters exactly as ``exp(-j w delay)`` (a
    rational approximation would bias the fitted dead time) and the backlash as its describing function.
    """
    omega = 2.0 * np.pi * np.asarray(frequency_hz)
    lag = 1.0 / (1.0 + 1j * omega * time_constant_s)
    response = scaling * lag * np.exp(-1j * omega * delay_s)
    if backlash_rad > 0:
        response = response * backlash_describing_function(scaling * command_amplitude * np.abs(lag), backlash_rad)
    return response


def fit_frf(frf: dict[str, np.ndarray], scaling: float, backlash_rad: float) -> tuple[float, float]:
    """Time constant and delay [s] by complex least squares (relative error, each dwell weighted equally)."""
    measured = frf["response"]

    def residual(x: np.ndarray) -> np.ndarray:
        model = frf_model(frf["frequency_hz"], frf["command_amplitude"], x[0], x[1], scaling, backlash_rad)
        error = (model - measured) / np.abs(measured)
        return np.concatenate([error.real, error.imag])

    result = least_squares(residual, x0=[0.01, 0.005], bounds=([1e-5, 0.0], [1.0, 0.2]), x_scale=[0.01, 0.005])
    return float(result.x[0]), float(result.x[1])


# ---- steps ------------------------------------------------------------------------------------------------------


@dataclass
class StepResult:
    step_time_s: float
    command_jump_rad: float
    initial_rad: float
    final_rad: float
    slope_rads: float
    onset_delay_s: float


def analyse_steps(test: RigTest, deflection: np.ndarray, step: IdentifyStepConfig, source: str) -> list[StepResult]:
    """Every command jump: pre-/post-step levels, ramp slope and onset delay; checks that each step settles."""
    dt = float(test.time[1] - test.time[0])
    jump_threshold = math.radians(step.jump_threshold_deg)
    jumps = np.flatnonzero(np.abs(np.diff(test.command)) > jump_threshold) + 1
    if jumps.size == 0:
        raise InputError(source, "step", "command steps (jumps larger than "
                         f"{step.jump_threshold_deg} deg within one sample)", "none")
    n_pre = max(2, int(round(step.pre_window_s / dt)))
    results = []
    for k in jumps:
        level = test.command[k]
        held = np.flatnonzero(np.abs(test.command[k:] - level) > 1e-9)
        stop = k + (held[0] if held.size else test.command.size - k)
        where = f"step at t = {test.time[k]:.4f} s"
        if k < n_pre:
            raise InputError(source, "step", f"{step.pre_window_s} s of data before each step", where)
        y0 = float(np.mean(deflection[k - n_pre:k]))
        n_settled = max(3, int((stop - k) * step.settled_fraction))
        tail_t, tail_y = test.time[stop - n_settled:stop], deflection[stop - n_settled:stop]
        drift = abs(np.polyfit(tail_t, tail_y, 1)[0]) * (tail_t[-1] - tail_t[0])
        if drift > math.radians(step.settle_tolerance_deg):
            raise InputError(source, "step", f"a deflection that settles within the hold (drift over the last "
                             f"{step.settled_fraction:.0%} below {step.settle_tolerance_deg} deg)",
                             f"{where}: drift {math.degrees(drift):.3f} deg")
        y_final = float(np.mean(tail_y))
        height = y_final - y0
        progress = (deflection[k:stop] - y0) / height
        first_past = np.flatnonzero(progress >= step.ramp_window[1])
        if abs(height) < 1e-6 or first_past.size == 0:
            raise InputError(source, "step", "a flap that follows each step", f"{where}: no motion")
        ramp = np.flatnonzero(progress[:first_past[0]] >= step.ramp_window[0])
        if ramp.size < 3:
            raise InputError(source, "step", "at least 3 samples on the rising edge of each step", where)
        slope, intercept = np.polyfit(test.time[k + ramp], deflection[k + ramp], 1)
        onset = (y0 - intercept) / slope
        # the jump happened between samples k-1 and k: take the midpoint as the step instant
        step_time = float(test.time[k]) - 0.5 * dt
        results.append(StepResult(step_time, float(level - test.command[k - 1]), y0, y_final, float(slope),
                                  float(onset - step_time)))
    return results


def rate_and_dead_time(steps: list[StepResult], min_amplitude_rad: float, source: str) -> tuple[float, float]:
    """Rate limit [rad/s] and dead time [s] from the steps large enough to be rate-limited.

    The rate limit is the largest ramp slope among them (a step that only just reaches the rate limit gives a
    lower slope, never a higher one); the dead time is the median onset delay of the steps whose slope is within
    2 % of it, i.e. that ramp at the rate limit from the first moving sample.
    """
    large = [s for s in steps if abs(s.command_jump_rad) >= min_amplitude_rad]
    if not large:
        raise InputError(source, "step", f"steps of at least {math.degrees(min_amplitude_rad):.1f} deg "
                         "(large enough to hit the rate limit)",
                         f"largest {max(abs(math.degrees(s.command_jump_rad)) for s in steps):.2f} deg")
    rate_limit = max(abs(s.slope_rads) for s in large)
    ramping = [s.onset_delay_s for s in large if abs(s.slope_rads) >= 0.98 * rate_limit]
    return float(rate_limit), float(np.median(ramping))


# ---- cyclic (backlash) ------------------------------------------------------------------------------------------


def linear_chain_response(test: RigTest, time_constant_s: float, dead_time_s: float, scaling: float,
                          offset_rad: float) -> np.ndarray:
    """Deflection the identified delay/scaling/lag chain would produce without backlash, ``(n_t,)``."""
    dt = float(test.time[1] - test.time[0])
    params = ActuatorParams(time_constant_s=time_constant_s, dead_time_s=dead_time_s, scaling=scaling)
    return simulate_actuators(test.command[:, None], params, dt)[:, 0] + offset_rad


def fit_backlash(test: RigTest, deflection: np.ndarray, servo: np.ndarray, central_fraction: float,
                 source: str) -> float:
    """Loop width b: mean lag of the flap behind the servo on rising minus falling engaged branches."""
    window = test.time >= float(test.attrs["analysis_start_s"])
    if np.count_nonzero(window) < 10:
        raise InputError(source, "cyclic", "samples after analysis_start_s", f"{np.count_nonzero(window)}")
    u = servo[window]
    mid, half_range = 0.5 * (u.max() + u.min()), 0.5 * (u.max() - u.min())
    central = np.abs(u - mid) < central_fraction * half_range
    speed = np.gradient(u)
    rising, falling = central & (speed > 0), central & (speed < 0)
    if not rising.any() or not falling.any():
        raise InputError(source, "cyclic", "a harmonic command with rising and falling branches", "none")
    gap = u - deflection[window]
    return float(np.mean(gap[rising]) - np.mean(gap[falling]))


# ---- everything for one flap ----------------------------------------------------------------------------------


@dataclass
class FlapIdentification:
    flap: str
    params: dict[str, float]  # the model parameters (identified-file keys, pipeline.settings.chain.CHAIN)
    diagnostics: dict[str, float]
    static: StaticFit
    frf: dict[str, np.ndarray]
    steps: list[StepResult]
    extra: dict[str, Any] = field(default_factory=dict)


def identify_flap(record: RigRecord, settings: IdentifyConfig) -> FlapIdentification:
    """Run the four analyses on one flap's rig record (see module docstring)."""
    source = str(record.path or record.flap)
    sensor = str(settings.deflection_sensor)
    if sensor not in ("laser", "hall"):
        raise InputError("identify.deflection_sensor", "value", "'laser' or 'hall'", repr(sensor))
    tests = record.tests
    deflection = {name: getattr(test, sensor) for name, test in tests.items()}

    levels = held_levels(tests["static"], deflection["static"], math.radians(settings.static.jump_threshold_deg),
                         settings.static.settled_fraction)
    static = fit_static(levels, math.radians(settings.static.saturation_tolerance_deg), f"{source}: test static")
    frf = measured_frf(tests["frf"], deflection["frf"])
    steps = analyse_steps(tests["step"], deflection["step"], settings.step, f"{source}: test step")
    rate_limit, dead_time = rate_and_dead_time(steps, math.radians(settings.step.rate_steps_min_amplitude_deg),
                                               f"{source}: test step")
    backlash = static.backlash_rad
    for _ in range(int(settings.iterations)):
        time_constant, frf_delay = fit_frf(frf, static.scaling, backlash)
        servo = linear_chain_response(tests["cyclic"], time_constant, dead_time, static.scaling, static.offset_rad)
        backlash = fit_backlash(tests["cyclic"], deflection["cyclic"], servo, settings.cyclic.central_fraction,
                                f"{source}: test cyclic")
    time_constant, frf_delay = fit_frf(frf, static.scaling, backlash)
    static.backlash_rad, static_backlash = backlash, static.backlash_rad  # the cyclic test defines b
    params = {"time_constant_s": time_constant, "dead_time_s": dead_time,
              "position_limit_rad": static.position_limit_rad, "rate_limit_rads": rate_limit,
              "backlash_rad": backlash, "scaling": static.scaling, "offset_rad": static.offset_rad}
    diagnostics = {"frf_delay_s": frf_delay, "static_backlash_rad": static_backlash,
                   "upper_plateau_rad": static.upper_plateau_rad,
                   "lower_plateau_rad": static.lower_plateau_rad, "hall_gain": static.hall_gain,
                   "hall_offset_rad": static.hall_offset_rad}
    return FlapIdentification(record.flap, params, diagnostics, static, frf, steps)
