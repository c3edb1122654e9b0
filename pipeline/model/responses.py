"""Frequency-domain characteristics of an ASE model used as calibration metrics (docs/model.md, "Calibration of the demonstrator")."""

from __future__ import annotations

import numpy as np

from pipeline.io.ase_model import ASEModel, FLAP_NAMES


def gust_to_wrbm_frf(model: ASEModel, freqs_hz: np.ndarray) -> np.ndarray:
    """WRBM per gust angle, M_x / alpha_G [N m/rad], complex, shape (n_freq,)."""
    return model.frequency_response(freqs_hz, ["gust_angle"], ["Mx"])[:, 0, 0]


def first_bending_frequency(model: ASEModel, f_min_hz: float = 2.0, f_max_hz: float = 20.0,
                            n_points: int = 2000) -> float:
    """Frequency of the largest gust -> WRBM response peak in [f_min, f_max] [Hz]."""
    f = np.linspace(f_min_hz, f_max_hz, n_points)
    return float(f[np.argmax(np.abs(gust_to_wrbm_frf(model, f)))])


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
