"""Linear closed-loop metrics of any linear controller on the ASE models (exact frequency-domain results).

Per airspeed: stability (spectral radius), first-bending-mode frequency and damping, WRBM reduction and
peak-to-peak at the reference frequency (one and two gust generators), the WRBM attenuation spectrum over the
chirp band (largest attenuation and amplification), the flap deflection and rate RMS and peak command under
the training chirp, and loop-at-a-time margins at the plant input.

Chirp statistics from frequency responses: a linear sweep of amplitude ``a`` over ``[f0, f1]`` spends equal
time per Hz, so the mean square of a response ``T`` over the sweep is ``(a^2 / 2) mean_{f in band} |T(f)|^2``.
Rates use the backward difference ``(1 - z^-1) / dt``, as :func:`pipeline.sim.response.rms_rate`.
"""

from __future__ import annotations

import numpy as np

from pipeline.settings import GustConfig, group
from pipeline.sim.peak_to_peak import reduction_pct
from pipeline.sim.response import attenuation_db, spectrum_extremes
from pipeline.sim.stability import (closed_loop_command_response, closed_loop_gust_response,
                                                 closed_loop_matrix, controller_response, disk_margin,
                                                 input_loop_transfer, input_sensitivity, mode_near,
                                                 plant_responses, spectral_radius, stability_margins)


def frequency_grid(band_hz: tuple[float, float], margin_freqs_hz: np.ndarray, reference_hz: float,
                   resolution_hz: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Union of a linear band grid and the log margin grid; returns (grid, mask of the band points)."""
    band = np.arange(band_hz[0], band_hz[1] + 0.5 * resolution_hz, resolution_hz)
    grid = np.unique(np.r_[band, margin_freqs_hz, reference_hz])
    in_band = np.isin(grid, band)
    return grid, in_band


def evaluate_controller(controller, model, settings, open_loop_mode_hz: float, gust_cfg: GustConfig) -> dict:
    """Metrics of ``controller`` on one airspeed's ``model`` (see the module docstring; the gust generators'
    amplitudes from the typed ``gust`` group); JSON-ready dict."""
    gust = group(gust_cfg, GustConfig, "gust")
    obs, cmds = controller.observation_names, controller.command_names
    flaps = tuple(c.removesuffix("_cmd") for c in cmds)
    freqs, in_band = frequency_grid(settings.analysis_band_hz, settings.margin_freqs_hz, settings.reference_hz)
    plant = plant_responses(model, obs, cmds, ("Mx",) + flaps, freqs)
    ss = controller.state_space()
    K = controller_response(ss, freqs, model.dt)
    T = closed_loop_gust_response(plant, K)  # (n_f, 1 + n_flaps, 1)
    U = closed_loop_command_response(plant, K)[:, :, 0]
    Acl = closed_loop_matrix(model, obs, cmds, ss)
    rho = spectral_radius(Acl)
    i_ref = int(np.argmin(np.abs(freqs - settings.reference_hz)))
    wrbm_open, wrbm_closed = np.abs(plant.ew[:, 0, 0]), np.abs(T[:, 0, 0])
    ratio_db = attenuation_db(wrbm_closed[in_band], wrbm_open[in_band])
    f_band = freqs[in_band]
    a = settings.objective.gust_amplitude_rad
    z = np.exp(2j * np.pi * freqs[in_band] * model.dt)
    flap_resp = T[in_band, 1:, 0]
    rate_resp = flap_resp * ((1 - 1 / z) / model.dt)[:, None]
    chirp_rms = lambda R: np.sqrt(0.5 * a**2 * np.mean(np.abs(R) ** 2, axis=0))  # noqa: E731
    amp1 = np.deg2rad(float(gust.one_generator_amplitude_deg))
    amp2 = np.deg2rad(float(gust.two_generator_amplitude_deg))
    freq_cl, zeta_cl = mode_near(Acl, model.dt, open_loop_mode_hz)
    freq_ol, zeta_ol = mode_near(model.Ad, model.dt, open_loop_mode_hz)
    stable = bool(rho < 1.0)
    # a margin exists only around a stable loop: an unstable one reports none (None), never a number
    margins = ({cmd: stability_margins(freqs, input_loop_transfer(plant.yu, K, j)).as_dict()
                for j, cmd in enumerate(cmds)} if stable else
               {cmd: {k: None for k in ("gain_margin_db", "gain_margin_freq_hz", "phase_margin_deg",
                                         "phase_margin_freq_hz")} for cmd in cmds})
    disk = disk_margin(freqs, input_sensitivity(plant.yu, K)) if stable else None
    extremes = spectrum_extremes(f_band, ratio_db, open_loop_gain=wrbm_open[in_band])
    return {
        "airspeed_ms": float(model.airspeed),
        "stable": stable,
        "spectral_radius": rho,
        "first_mode_open_loop": {"frequency_hz": freq_ol, "damping_ratio": zeta_ol},
        "first_mode_closed_loop": {"frequency_hz": freq_cl, "damping_ratio": zeta_cl},
        "wrbm_reduction_pct_at_reference": float(reduction_pct(wrbm_open[i_ref], wrbm_closed[i_ref])),
        "wrbm_p2p_open_one_generator_nm": float(2 * amp1 * wrbm_open[i_ref]),
        "wrbm_p2p_closed_one_generator_nm": float(2 * amp1 * wrbm_closed[i_ref]),
        "wrbm_p2p_open_two_generators_nm": float(2 * amp2 * wrbm_open[i_ref]),
        "wrbm_p2p_closed_two_generators_nm": float(2 * amp2 * wrbm_closed[i_ref]),
        **extremes,
        "chirp_rms_flap_deg": dict(zip(flaps, np.rad2deg(chirp_rms(flap_resp)).tolist())),
        "chirp_rms_flap_rate_degs": dict(zip(flaps, np.rad2deg(chirp_rms(rate_resp)).tolist())),
        "chirp_peak_command_deg": dict(zip(flaps, np.rad2deg(a * np.abs(U[in_band]).max(axis=0)).tolist())),
        "margins_at_plant_input": margins,
        "disk_margin": None if disk is None else {"alpha": disk.alpha, "gain_margin_db": disk.gain_margin_db,
                                                   "phase_margin_deg": disk.phase_margin_deg,
                                                   "frequency_hz": disk.frequency_hz,
                                                   "sensitivity_peak_db": disk.sensitivity_peak_db},
    }


def attenuation_curve(controller, model, settings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frequency [Hz], open-loop |WRBM/gust| [N m/rad], closed-loop |WRBM/gust|) over the analysis band."""
    f = np.arange(settings.analysis_band_hz[0], settings.analysis_band_hz[1], 0.02)
    plant = plant_responses(model, controller.observation_names, controller.command_names, ("Mx",), f)
    K = controller_response(controller.state_space(), f, model.dt)
    return f, np.abs(plant.ew[:, 0, 0]), np.abs(closed_loop_gust_response(plant, K)[:, 0, 0])


# ---- tidy tables (CSV for ``dvc plots``) ---------------------------------------------------------------------

#: Columns of :func:`evaluation_rows`: keys of :func:`evaluate_controller`'s result, nested ones joined by ``_``.
EVALUATION_COLUMNS = ("airspeed_ms", "stable", "spectral_radius", "wrbm_reduction_pct_at_reference",
                      "max_attenuation_db", "max_attenuation_frequency_hz", "max_amplification_db",
                      "max_amplification_frequency_hz", "first_mode_closed_loop_frequency_hz",
                      "first_mode_closed_loop_damping_ratio", "first_mode_open_loop_damping_ratio")
#: Columns of :func:`margin_rows` after ``airspeed_ms`` and ``channel``: :class:`~pipeline.sim.stability.Margins`.
MARGIN_COLUMNS = ("gain_margin_db", "gain_margin_freq_hz", "phase_margin_deg", "phase_margin_freq_hz")


def _flattened(entry: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` -> ``{"a_b": 1}``."""
    flat = {}
    for key, value in entry.items():
        flat.update(_flattened(value, f"{prefix}{key}_") if isinstance(value, dict) else {prefix + key: value})
    return flat


def evaluation_rows(evaluations: list[dict]) -> list[list]:
    """One row per airspeed of :func:`evaluate_controller` results (JSON-read or fresh), in
    :data:`EVALUATION_COLUMNS` order; ``None`` where a value is missing (written as an empty cell)."""
    return [[_flattened(e).get(c) for c in EVALUATION_COLUMNS] for e in evaluations]


def margin_rows(evaluations: list[dict]) -> list[list]:
    """One row per airspeed and command channel: ``[airspeed_ms, channel, *MARGIN_COLUMNS]`` (dB, Hz, deg, Hz;
    ``None`` where the loop does not cross); none for an evaluation without margins (a headline entry)."""
    return [[e["airspeed_ms"], channel, *(m.get(c) for c in MARGIN_COLUMNS)]
            for e in evaluations for channel, m in e.get("margins_at_plant_input", {}).items()]
