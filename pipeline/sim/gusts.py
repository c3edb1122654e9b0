"""Gust-angle time histories: the training chirp, harmonic gusts and the discrete 1-cos gust (paper Eq. 10).

All functions return the gust angle alpha_G [rad] sampled at ``t = k * dt``, shape (n_steps,).
"""

from __future__ import annotations

import numpy as np


def linear_chirp(n_steps: int, dt: float, f0_hz: float, f1_hz: float, sweep_s: float,
                 amplitude_rad: float) -> np.ndarray:
    """Linear frequency sweep ``f(t) = f0 + (f1 - f0) t / sweep_s`` for ``t < sweep_s``, zero afterwards.

    The phase is the integral of ``2 pi f(t)``, so the sweep starts at zero gust angle with zero phase.
    """
    t = np.arange(n_steps) * dt
    phase = 2 * np.pi * (f0_hz * t + 0.5 * (f1_hz - f0_hz) / sweep_s * t**2)
    return np.where(t < sweep_s, amplitude_rad * np.sin(phase), 0.0)


def harmonic(n_steps: int, dt: float, frequency_hz: float, amplitude_rad: float) -> np.ndarray:
    """Sinusoidal gust ``A sin(2 pi f t)``."""
    t = np.arange(n_steps) * dt
    return amplitude_rad * np.sin(2 * np.pi * frequency_hz * t)


def one_minus_cos(n_steps: int, dt: float, airspeed_ms: float, gradient_m: float, amplitude_rad: float,
                  start_s: float) -> np.ndarray:
    """Discrete gust, paper Eq. 10: ``alpha_hat [1 - cos(2 pi U (t - t_s) / (2 H))]`` for one gust length.

    The encounter lasts ``2 H / U`` seconds from ``start_s``; the peak gust angle is ``2 * amplitude_rad``
    (Eq. 10 has no factor 1/2).
    """
    t = np.arange(n_steps) * dt - start_s
    duration = 2.0 * gradient_m / airspeed_ms
    inside = (t >= 0.0) & (t <= duration)
    return np.where(inside, amplitude_rad * (1.0 - np.cos(2.0 * np.pi * airspeed_ms * t / (2.0 * gradient_m))), 0.0)
