"""Command histories of the four actuator ground tests (paper Section 2.5, Fig. 2).

Each generator returns the command ``(n_t,)`` [rad] sampled at ``sample_rate_hz`` from t = 0, plus the
test's metadata. Degrees appear only in the config keys.

- FRF: sine dwells at a list of frequencies, each faded in, left to settle, then analysed over whole periods.
- static: a slow staircase 0 -> +range -> -range -> 0; each level is held until the flap has settled.
- step: for each amplitude and sign, the flap is first brought to the start level moving in the step's
  direction (so the linkage play is already taken up and the step onset shows the pure dead time), then the
  command jumps by the amplitude, is held, and is ramped back slowly.
- cyclic: a low-amplitude sine, several periods, for the backlash hysteresis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pipeline.settings.actuators import (CyclicTestConfig, FrfTestConfig, RigConfig, StaticTestConfig,
                                         StepTestConfig)

import numpy as np

TEST_TYPES = ("frf", "static", "step", "cyclic")


@dataclass
class TestCommand:
    """One test's command history [rad] and metadata (``dwells`` for the FRF, ``attrs`` for all)."""

    name: str
    command: np.ndarray
    attrs: dict[str, Any] = field(default_factory=dict)
    dwells: dict[str, np.ndarray] | None = None  # frequency_hz, start_s, stop_s of the FRF analysis windows


def _whole_periods(duration_s: float, frequency_hz: float, minimum: int) -> int:
    return max(minimum, math.ceil(duration_s * frequency_hz - 1e-9))


def frf_command(test: FrfTestConfig, sample_rate_hz: float) -> TestCommand:
    """Sine dwells; the analysis window of each dwell starts after fade-in and settling, on a period boundary."""
    amplitude = math.radians(test.amplitude_deg)
    pieces, frequencies, starts, stops = [], [], [], []
    t0 = 0.0
    for frequency in test.frequencies_hz:
        fade_periods = _whole_periods(test.fade_in_min_s, frequency, 1)
        settle_periods = _whole_periods(test.settle_min_s, frequency, fade_periods + 1)
        analysis_periods = _whole_periods(test.analysis_min_s, frequency, int(test.analysis_min_periods))
        duration = (settle_periods + analysis_periods) / frequency
        n = int(round(duration * sample_rate_hz))
        t = np.arange(n) / sample_rate_hz
        envelope = np.clip(t * frequency / fade_periods, 0.0, 1.0)  # linear fade-in avoids a rate-limited start
        pieces.append(amplitude * envelope * np.sin(2.0 * np.pi * frequency * t))
        frequencies.append(frequency)
        starts.append(t0 + settle_periods / frequency)
        stops.append(t0 + n / sample_rate_hz)
        t0 += n / sample_rate_hz
    dwells = {"frequency_hz": np.array(frequencies, float), "start_s": np.array(starts), "stop_s": np.array(stops)}
    return TestCommand("frf", np.concatenate(pieces), {"amplitude_rad": amplitude}, dwells)


def static_command(test: StaticTestConfig, sample_rate_hz: float) -> TestCommand:
    """Staircase 0 -> +range -> -range -> 0 in increments, each level held ``hold_s``."""
    top, increment = test.range_deg, test.increment_deg
    up = np.arange(0.0, top + 1e-9, increment)
    levels_deg = np.concatenate([up, up[::-1][1:], -up[1:], -up[::-1][1:]])
    n_hold = int(round(test.hold_s * sample_rate_hz))
    return TestCommand("static", np.repeat(np.radians(levels_deg), n_hold), {"hold_s": float(test.hold_s)})


def _ramp(start: float, stop: float, rate: float, sample_rate_hz: float) -> np.ndarray:
    n = max(1, int(round(abs(stop - start) / rate * sample_rate_hz)))
    return np.linspace(start, stop, n + 1)[1:]


def step_command(test: StepTestConfig, sample_rate_hz: float) -> TestCommand:
    """Preloaded steps of each amplitude, positive and negative, from zero."""
    ramp_rate = math.radians(test.ramp_rate_degs)
    preload = math.radians(test.preload_deg)
    n_before = int(round(test.hold_before_s * sample_rate_hz))
    n_after = int(round(test.hold_after_s * sample_rate_hz))
    pieces = [np.zeros(n_before)]
    for amplitude_deg in test.amplitudes_deg:
        for sign in (1.0, -1.0):
            amplitude = sign * math.radians(amplitude_deg)
            pieces += [
                _ramp(0.0, -sign * preload, ramp_rate, sample_rate_hz),  # move away ...
                _ramp(-sign * preload, 0.0, ramp_rate, sample_rate_hz),  # ... and back: play taken up
                np.zeros(n_before),
                np.full(n_after, amplitude),  # the step
                _ramp(amplitude, 0.0, ramp_rate, sample_rate_hz),
            ]
    return TestCommand("step", np.concatenate(pieces), {"hold_after_s": float(test.hold_after_s)})


def cyclic_command(test: CyclicTestConfig, sample_rate_hz: float) -> TestCommand:
    """Low-amplitude sine; the analysis starts after ``settle_periods``."""
    n = int(round(test.periods / test.frequency_hz * sample_rate_hz))
    t = np.arange(n) / sample_rate_hz
    command = math.radians(test.amplitude_deg) * np.sin(2.0 * np.pi * test.frequency_hz * t)
    return TestCommand("cyclic", command, {"analysis_start_s": test.settle_periods / test.frequency_hz})


def all_test_commands(rig_cfg: RigConfig) -> dict[str, TestCommand]:
    """The four tests' commands for the rig config group."""
    fs = float(rig_cfg.sample_rate_hz)
    return {
        "frf": frf_command(rig_cfg.frf, fs),
        "static": static_command(rig_cfg.static, fs),
        "step": step_command(rig_cfg.step, fs),
        "cyclic": cyclic_command(rig_cfg.cyclic, fs),
    }
