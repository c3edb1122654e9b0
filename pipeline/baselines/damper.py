"""Classical acceleration-feedback damper: integrated acceleration, band-passed around the first bending mode.

The controller is the SISO filter::

    delta_cmd = k * BP(s) / (s + w_leak) * sum_i c_i acc_i,     BP(s) = 2 zeta_b w_b s / (s^2 + 2 zeta_b w_b s + w_b^2)

The leaky integrator turns acceleration into velocity (velocity feedback is what adds damping); ``BP`` has
unit gain and zero phase at ``w_b`` and removes the low-frequency drift and the high-frequency modes. It is
discretised with Tustin's method at ``dt``. Tuning searches the gain ``k`` (with its sign) and the band-pass
centre ``w_b`` for the largest WRBM reduction at the reference frequency among the designs with a gain
margin and a phase margin of at least the required values.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pipeline.sim.stability import (PlantResponses, closed_loop_gust_response, closed_loop_matrix,
                                                 controller_response, input_loop_transfer, plant_responses,
                                                 spectral_radius, stability_margins)


def damper_filter(gain: float, centre_hz: float, bandpass_damping: float, leak_hz: float, dt: float):
    """Discrete (Tustin) SISO damper filter as matrices (A, B, C, D): blended acceleration in, command out."""
    import control

    wb, wl = 2 * np.pi * centre_hz, 2 * np.pi * leak_hz
    band_pass = control.tf([2 * bandpass_damping * wb, 0.0], [1.0, 2 * bandpass_damping * wb, wb**2])
    integrator = control.tf([1.0], [1.0, wl])
    sys = control.sample_system(control.ss(gain * band_pass * integrator), dt, method="tustin")
    return (np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D))


def blend(filter_ss, sensor_weights: np.ndarray):
    """Filter driven by the observation vector through ``sensor_weights`` (n_obs,): matrices (A, B, C, D)."""
    A, B, C, D = filter_ss
    w = np.asarray(sensor_weights, dtype=float)[None, :]
    return A, B @ w, C, D @ w


@dataclass(frozen=True)
class DamperDesign:
    """Tuned damper: filter parameters, its controller matrices and the margins it was accepted with."""

    gain: float
    centre_hz: float
    controller_ss: tuple
    wrbm_reduction: float
    gain_margin_db: float
    phase_margin_deg: float
    candidates_tried: int
    wall_time_s: float


def tune_damper(model, observation_names, command_name: str, sensor_weights: np.ndarray, first_mode_hz: float,
                reference_hz: float, bandpass_damping: float, leak_hz: float, min_gain_margin_db: float,
                min_phase_margin_deg: float, gains: np.ndarray, centre_factors: np.ndarray,
                margin_freqs_hz: np.ndarray) -> DamperDesign:
    """Grid search of gain (both signs) and band-pass centre (``centre_factors * first_mode_hz``).

    Accepts a candidate only if the closed loop on ``model`` is stable and both margins meet the minimum;
    returns the accepted candidate with the largest WRBM (``Mx``) reduction at ``reference_hz``.
    Raises ``RuntimeError`` when no candidate qualifies.
    """
    start = time.perf_counter()
    freqs = np.unique(np.r_[margin_freqs_hz, reference_hz])
    i_ref = int(np.argmin(np.abs(freqs - reference_hz)))
    plant = plant_responses(model, observation_names, [command_name], ["Mx"], freqs)
    at_ref = PlantResponses(freqs[i_ref:i_ref + 1], plant.yu[i_ref:i_ref + 1], plant.yw[i_ref:i_ref + 1],
                            plant.eu[i_ref:i_ref + 1], plant.ew[i_ref:i_ref + 1])
    open_loop = abs(plant.ew[i_ref, 0, 0])
    # Margins and the reduction come from frequency responses (cheap); the eigenvalue check of the full
    # closed loop (~0.1 s on the 235-state model) is done only on the best candidates, best first, until
    # one is stable.
    candidates, tried = [], 0
    for factor in centre_factors:
        # The filter is linear in its gain: discretise and evaluate it once per centre frequency.
        A, B, C, D = blend(damper_filter(1.0, factor * first_mode_hz, bandpass_damping, leak_hz, model.dt),
                           sensor_weights)
        K_unit = controller_response((A, B, C, D), freqs, model.dt)
        for gain in np.r_[gains, -np.asarray(gains)]:
            tried += 1
            K = gain * K_unit
            margins = stability_margins(freqs, input_loop_transfer(plant.yu, K, 0))
            if margins.gain_margin_db < min_gain_margin_db or margins.phase_margin_deg < min_phase_margin_deg:
                continue
            reduction = 1.0 - abs(closed_loop_gust_response(at_ref, K[i_ref:i_ref + 1])[0, 0, 0]) / open_loop
            candidates.append((reduction, gain, factor * first_mode_hz, (A, B, gain * C, gain * D), margins))
    best = None
    for candidate in sorted(candidates, key=lambda c: -c[0]):
        if spectral_radius(closed_loop_matrix(model, observation_names, [command_name], candidate[3])) < 1.0:
            best = candidate
            break
    if best is None:
        raise RuntimeError("no damper gain meets the margin requirements; widen the gain grid")
    reduction, gain, centre, ss, margins = best
    return DamperDesign(gain=float(gain), centre_hz=float(centre), controller_ss=ss, wrbm_reduction=float(reduction),
                        gain_margin_db=margins.gain_margin_db, phase_margin_deg=margins.phase_margin_deg,
                        candidates_tried=tried, wall_time_s=time.perf_counter() - start)
