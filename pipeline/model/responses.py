"""Frequency-domain characteristics of an ASE model used as calibration metrics (docs/model.md, "Calibration of the demonstrator")."""

from __future__ import annotations

import numpy as np

from pipeline.io.ase_model import ASEModel, FLAP_NAMES


def gust_to_wrbm_frf(model: ASEModel, freqs_hz: np.ndarray) -> np.ndarray:
    """WRBM per gust angle, M_x / alpha_G [N m/rad], complex, shape (n_freq,)."""
    return model.frequency_response(freqs_hz, ["gust_angle"], ["Mx"])[:, 0, 0]


FIRST_BENDING_BAND_HZ = (2.0, 20.0)


FIRST_BENDING_LATTICE_HZ = 1e-4
"""Spacing [Hz] of the absolute frequency lattice (multiples of it) on which the first bending peak is refined."""


def first_bending_frequency(model: ASEModel, band_hz: tuple[float, float] = FIRST_BENDING_BAND_HZ,
                            n_points: int = 2000) -> float:
    """Frequency [Hz] of the largest gust -> WRBM response peak inside ``band_hz`` (the first bending mode of a
    wing whose WRBM is dominated by it; the one definition, used by the model metrics, the reference frequency,
    the baselines and the comparison), to 1e-6 Hz.

    Three steps: the peak is bracketed on ``n_points`` points of ``np.linspace(f_min, f_max, n_points)``; then
    the largest ``|H|`` on the absolute lattice ``k * FIRST_BENDING_LATTICE_HZ`` (integer ``k``) within one
    coarse step either side; then the vertex of the parabola through that lattice point and its neighbours,
    rounded to 1e-6 Hz. Why a lattice, not a minimiser: near a lightly damped peak ``|H|`` is flat to machine
    precision over ~1e-6 Hz, so a minimiser's answer depends on where it starts (the band); the lattice points
    do not, so any band that holds the peak gives the same number (before, the model metrics' 2-20 Hz grid and
    the baselines' ``first_mode_band_hz`` 4-15 Hz at 0.01 Hz gave 8.6093 and 8.6100 Hz for the demonstrator).
    """
    f_min, f_max = (float(x) for x in band_hz)
    if not 0.0 <= f_min < f_max:
        raise ValueError(f"first_bending_frequency: band_hz must be increasing and non-negative, got {band_hz!r}")
    f = np.linspace(f_min, f_max, n_points)
    coarse = float(f[int(np.argmax(np.abs(gust_to_wrbm_frf(model, f))))])
    step = FIRST_BENDING_LATTICE_HZ
    span = int(np.ceil((f[1] - f[0]) / step)) + 1
    k = np.arange(round(coarse / step) - span, round(coarse / step) + span + 1)
    lattice = k * step
    magnitude = np.abs(gust_to_wrbm_frf(model, lattice))
    j = int(np.clip(np.argmax(magnitude), 1, k.size - 2))
    y0, y1, y2 = magnitude[j - 1:j + 2]
    curvature = y0 - 2.0 * y1 + y2
    vertex = lattice[j] + (0.5 * step * (y0 - y2) / curvature if curvature < 0.0 else 0.0)
    return round(float(vertex), 6)


def reference_frequency(model: ASEModel, configured_hz: float | None = None, resolution_hz: float = 0.1) -> float:
    """The run's reference test frequency [Hz]: the harmonic-gust test point of the headline metrics and of the
    metric keys (:mod:`pipeline.io.metric_keys`).

    ``configured_hz`` (``gust.reference_frequency_hz``) when given, else the first bending frequency of
    ``model`` (the design model, at ``flow.airspeed_ms``) rounded to ``resolution_hz``
    (``gust.reference_frequency_resolution_hz``), so that small model changes keep the test point and the keys:
    8.6 Hz for the built-in demonstrator (first bending 8.61 Hz at 30 m/s).
    """
    if configured_hz is not None:
        return float(configured_hz)
    steps = round(first_bending_frequency(model) / float(resolution_hz))
    return round(steps * float(resolution_hz), 9)


def harmonic_wrbm_peak_to_peak(model: ASEModel, frequency_hz: float, amplitude_rad: float) -> float:
    """Steady-state open-loop peak-to-peak WRBM [N m] for a harmonic gust angle of the given amplitude."""
    return float(2.0 * amplitude_rad * np.abs(gust_to_wrbm_frf(model, np.array([frequency_hz]))[0]))


def flap_wrbm_authority(model: ASEModel, frequency_hz: float) -> dict[str, float]:
    """|WRBM / flap command| [N m/rad] of each flap at one frequency."""
    H = model.frequency_response(np.array([frequency_hz]), [f"{f}_cmd" for f in FLAP_NAMES], ["Mx"])[0, 0]
    return {name: float(abs(h)) for name, h in zip(FLAP_NAMES, H)}


def with_frequency(frequencies_hz, frequency_hz: float, tol_hz: float = 1e-9) -> list[float]:
    """``frequencies_hz`` [Hz] sorted, with ``frequency_hz`` added where it is not one of them: test matrices
    always contain the reference frequency of the metrics, whatever the wing."""
    out = sorted(float(f) for f in frequencies_hz)
    if not any(abs(f - frequency_hz) <= tol_hz for f in out):
        out = sorted(out + [float(frequency_hz)])
    return out
