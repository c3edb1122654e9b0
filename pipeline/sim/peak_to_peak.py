"""Processing of harmonic-gust records: steady peak-to-peak amplitude per run, statistics over repeats.

Pure functions, arrays in and numbers out. The peak-to-peak WRBM of a run is taken from the steady part of the
record only: the start-up transient is cut, the record is low-pass filtered without phase shift well above the
excitation frequency (so sensor noise does not inflate every maximum and minimum), split into whole excitation
cycles, and the median of the per-cycle peak-to-peak values is the run's value (so a single disturbed cycle does
not move it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps


def steady_peak_to_peak(x: np.ndarray, sample_rate_hz: float, frequency_hz: float, transient_s: float = 2.0,
                        lowpass_factor: float = 0.0, min_cycles: int = 3) -> float:
    """Median per-cycle peak-to-peak value of a harmonic record after its transient.

    Parameters
    ----------
    x : (n_t,) record, any unit (the result has the same unit).
    sample_rate_hz : sampling rate [Hz].
    frequency_hz : excitation frequency [Hz]; cycles are ``1 / frequency_hz`` long.
    transient_s : length of the start-up part that is discarded [s].
    lowpass_factor : zero-phase 4th-order Butterworth low-pass at ``lowpass_factor * frequency_hz`` before the
        peaks are taken (keeps the fundamental and its first harmonics; 0, the default, disables it). Skipped
        when the cut-off is at or above 0.9 of the Nyquist frequency.
    min_cycles : fewer whole cycles than this in the steady part raise ``ValueError``.
    """
    x = np.asarray(x, dtype=float)
    start = int(round(transient_s * sample_rate_hz))
    steady = x[start:]
    samples_per_cycle = sample_rate_hz / frequency_hz
    n_cycles = int(len(steady) // samples_per_cycle)
    if n_cycles < min_cycles:
        raise ValueError(f"steady part holds {n_cycles} whole cycles of {frequency_hz:g} Hz, need {min_cycles}")
    cutoff = lowpass_factor * frequency_hz
    if lowpass_factor > 0 and cutoff < 0.9 * sample_rate_hz / 2:
        sos = sps.butter(4, cutoff, fs=sample_rate_hz, output="sos")
        # Filter the whole record, then cut: the filter's own start-up stays inside the discarded transient.
        steady = sps.sosfiltfilt(sos, x)[start:]
    # Cycle boundaries at fractional sample positions, rounded: no drift over many cycles.
    edges = np.round(np.arange(n_cycles + 1) * samples_per_cycle).astype(int)
    p2p = [np.ptp(steady[a:b]) for a, b in zip(edges[:-1], edges[1:])]
    return float(np.median(p2p))


def filter_residual_rms(x: np.ndarray, sample_rate_hz: float, frequency_hz: float, transient_s: float = 2.0,
                        lowpass_factor: float = 4.0) -> float:
    """RMS of what the low-pass of :func:`steady_peak_to_peak` (``lowpass_factor``) removes from the steady part
    of ``x`` (same unit as ``x``): the number that must stand beside a filtered peak-to-peak."""
    x = np.asarray(x, dtype=float)
    cutoff = lowpass_factor * frequency_hz
    if lowpass_factor <= 0 or cutoff >= 0.9 * sample_rate_hz / 2:
        return 0.0
    sos = sps.butter(4, cutoff, fs=sample_rate_hz, output="sos")
    start = int(round(transient_s * sample_rate_hz))
    return float(np.sqrt(np.mean((x - sps.sosfiltfilt(sos, x))[start:] ** 2)))


@dataclass(frozen=True)
class RepeatStatistics:
    """Mean and sample standard deviation (ddof = 1; 0 for a single run) of repeated runs."""

    mean: float
    std: float
    n: int

    @classmethod
    def of(cls, values) -> "RepeatStatistics":
        values = np.asarray(values, dtype=float)
        if values.size == 0:
            raise ValueError("no runs to average")
        std = float(np.std(values, ddof=1)) if values.size > 1 else 0.0
        return cls(mean=float(np.mean(values)), std=std, n=int(values.size))


def reduction_pct(open_loop, closed_loop):
    """Load reduction of the closed loop relative to the open loop, ``100 (1 - closed / open)`` [%] (positive =
    less load); the loads in any one unit.

    Numbers and arrays broadcast as NumPy does; xarray DataArrays stay DataArrays (coordinates aligned as in
    xarray's arithmetic, attributes dropped). The one definition of the number: every reduction in the metrics
    is computed here, in this order of operations, so the same inputs give the same bits everywhere.
    """
    return 100.0 * (1.0 - _operand(closed_loop) / _operand(open_loop))


def _operand(x):
    # A DataArray passes through so its coordinates survive (np.asarray would drop them); numbers and lists
    # become arrays, so a list of loads divides elementwise.
    return x if hasattr(x, "coords") else np.asarray(x)


def windowed_peak_to_peak(t: np.ndarray, x: np.ndarray, frequency_hz: float, window_cycles: int = 4):
    """Peak-to-peak envelope of a long record in consecutive windows of ``window_cycles`` excitation cycles.

    Used for records in which the controller changes during the run (Figs. 14 and 15). Returns window centre
    times (n_w,) [s] and the peak-to-peak value per window (n_w,).
    """
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    window_s = window_cycles / frequency_hz
    edges = np.arange(t[0], t[-1] - window_s + 1e-12, window_s)
    centres, p2p = [], []
    for a in edges:
        inside = (t >= a) & (t < a + window_s)
        centres.append(a + window_s / 2)
        p2p.append(np.ptp(x[inside]))
    return np.array(centres), np.array(p2p)


def per_cycle_peak_to_peak(t: np.ndarray, x: np.ndarray, frequency_hz: float, t_start: float, t_end: float,
                           settle_s: float = 1.0) -> np.ndarray:
    """The peak-to-peak of every whole excitation cycle of ``x`` between ``t_start + settle_s`` and ``t_end``
    [s] (unfiltered): (n_cycles,), e.g. for the cycle-to-cycle scatter beside :func:`interval_peak_to_peak`."""
    t = np.asarray(t, dtype=float)
    inside = (t >= t_start + settle_s) & (t < t_end)
    steady = np.asarray(x, dtype=float)[inside]
    samples_per_cycle = 1.0 / np.median(np.diff(t)) / frequency_hz
    n_cycles = int(len(steady) // samples_per_cycle)
    edges = np.round(np.arange(n_cycles + 1) * samples_per_cycle).astype(int)
    return np.array([np.ptp(steady[a:b]) for a, b in zip(edges[:-1], edges[1:])])


def interval_peak_to_peak(t: np.ndarray, x: np.ndarray, frequency_hz: float, t_start: float, t_end: float,
                          settle_s: float = 1.0) -> float:
    """Median per-cycle peak-to-peak of ``x`` between ``t_start + settle_s`` and ``t_end`` [s]."""
    t = np.asarray(t, dtype=float)
    inside = (t >= t_start) & (t < t_end)
    sample_rate = 1.0 / np.median(np.diff(t))
    return steady_peak_to_peak(np.asarray(x)[inside], sample_rate, frequency_hz, transient_s=settle_s,
                               min_cycles=2)
