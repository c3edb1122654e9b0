"""Training metrics of a controller on a linear ASE model: harmonic-gust WRBM reduction and chirp attenuation.

Generic over :class:`~pipeline.sim.controller.Controller`. The closed loops are run by the verification
simulator (:func:`pipeline.sim.engine.simulate`) with the model's linear actuators and ideal
sensors, open and closed loop in one batch, and the numbers are computed by the shared metric functions of
:mod:`pipeline.sim.response`, so training, verification and the wind-tunnel comparison agree.

- Harmonic gust (paper Fig. 12): steady-state peak-to-peak WRBM (per-cycle median after the transient),
  closed vs. open loop, reduction ``100 (1 - cl / ol)`` %.
- Chirp (paper Fig. 10): WRBM attenuation ``20 log10 |H_cl(f) / H_ol(f)|`` dB (H1 estimate of gust -> WRBM);
  the maximum attenuation and its frequency.
- Rest: the closed loop from rest without gust; the largest flap deflection in its last second. The quiet end of
  every training episode asks for zero actuation without disturbance (paper Sec. 3.4); because the measured
  deflection is fed back, a policy can instead hold the flap at a non-zero fixed point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim.controller import Controller
from pipeline.sim.gusts import harmonic, linear_chirp
from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import ASEModel
from pipeline.settings import GustConfig, group
from pipeline.sim.engine import OFF, simulate
from pipeline.sim.response import chirp_attenuation_spectrum, harmonic_peak_to_peak, reduction_pct, spectrum_extremes

WRBM = "Mx"


@dataclass(frozen=True)
class HarmonicResult:
    frequency_hz: float
    wrbm_p2p_open: float      # N m
    wrbm_p2p_closed: float    # N m

    @property
    def reduction_pct(self) -> float:
        return float(reduction_pct(self.wrbm_p2p_open, self.wrbm_p2p_closed))


@dataclass(frozen=True)
class ChirpResult:
    frequency_hz: np.ndarray      # (n_f,)
    attenuation_db: np.ndarray    # (n_f,), negative = load reduced
    open_loop_gain: np.ndarray    # (n_f,) |H_open| gust -> WRBM [N m/rad] (H1 estimate), for locating the mode

    @property
    def extremes(self) -> dict:
        """The spectrum's extremes as the verify stage defines them (:func:`~pipeline.sim.response.
        spectrum_extremes`: counted where the open loop is within 20 dB of its peak; raw values beside)."""
        return spectrum_extremes(self.frequency_hz, self.attenuation_db, self.open_loop_gain)

    @property
    def max_attenuation_db(self) -> float:
        """Largest reduction in dB, as a positive number (gated, as in verify)."""
        return float(self.extremes["max_attenuation_db"])

    @property
    def max_attenuation_frequency_hz(self) -> float:
        return float(self.extremes["max_attenuation_frequency_hz"])

    @property
    def open_loop_peak_hz(self) -> float:
        """Frequency of the largest open-loop gust->WRBM gain (the first bending mode)."""
        return float(self.frequency_hz[np.argmax(self.open_loop_gain)])


def _open_and_closed(model: ASEModel, controller: Controller, gust: np.ndarray) -> np.ndarray:
    """WRBM histories (2, n_t): row 0 closed loop, row 1 open loop, for the gust history (n_t,)."""
    schedule = np.zeros((2, len(gust)), dtype=int)
    schedule[1] = OFF
    result = simulate(model, controller, np.vstack([gust, gust]), outputs=(WRBM,), schedule=schedule)
    return result.output(WRBM)


def harmonic_wrbm_reduction(model: ASEModel, controller: Controller, frequency_hz: float,
                            amplitude_rad: float, duration_s: float = 10.0) -> HarmonicResult:
    """Steady-state peak-to-peak WRBM under a harmonic gust, closed vs. open loop."""
    n_t = int(round(duration_s / model.dt))
    wrbm = _open_and_closed(model, controller, harmonic(n_t, model.dt, frequency_hz, amplitude_rad))
    p2p = harmonic_peak_to_peak(wrbm, model.dt, frequency_hz)
    return HarmonicResult(frequency_hz=frequency_hz, wrbm_p2p_open=float(p2p[1]), wrbm_p2p_closed=float(p2p[0]))


def chirp_attenuation(model: ASEModel, controller: Controller, f0_hz: float, f1_hz: float, sweep_s: float,
                      amplitude_rad: float) -> ChirpResult:
    """WRBM attenuation spectrum from a linear chirp over ``[f0, f1]`` (the chirp's band, edges excluded)."""
    dt = model.dt
    gust = linear_chirp(int(round(sweep_s / dt)), dt, f0_hz, f1_hz, sweep_s, amplitude_rad)
    wrbm = _open_and_closed(model, controller, gust)
    band = (f0_hz + 0.2, f1_hz - 0.2)
    spectrum = chirp_attenuation_spectrum(gust, wrbm[1], wrbm[0], dt, band)
    return ChirpResult(frequency_hz=spectrum.frequency_hz, attenuation_db=spectrum.attenuation_db,
                       open_loop_gain=spectrum.open_loop_gain)


def rest_flap_offset(model: ASEModel, controller: Controller, duration_s: float = 5.0) -> float:
    """Largest |deflection| [rad] of the controller's flaps over the last second of a gust-free closed loop
    started at rest (``duration_s`` long)."""
    n_t = int(round(duration_s / model.dt))
    flaps = [name.removesuffix("_cmd") for name in controller.command_names]
    result = simulate(model, controller, np.zeros(n_t), outputs=tuple(flaps))
    last_second = min(n_t, int(round(1.0 / model.dt)))
    return float(np.abs(result.outputs[0, :, -last_second:]).max())


def training_metrics(model: ASEModel, controller: Controller, gust_cfg: GustConfig, reference_hz: float):
    """``(metrics, harmonic, chirp)``: the entries of ``metrics/train_<set>.json`` and the underlying results.

    ``gust_cfg`` is the typed ``gust`` group (one-generator amplitude, chirp); ``reference_hz`` the run's
    reference frequency (:func:`pipeline.model.responses.reference_frequency` of the training model) [Hz].
    """
    gust = group(gust_cfg, GustConfig, "gust")
    amplitude = np.deg2rad(float(gust.one_generator_amplitude_deg))
    harmonic_result = harmonic_wrbm_reduction(model, controller, float(reference_hz), amplitude)
    chirp = gust.chirp
    chirp_result = chirp_attenuation(model, controller, float(chirp.f0_hz), float(chirp.f1_hz),
                                     float(chirp.sweep_s), np.deg2rad(float(chirp.amplitude_deg)))
    return {
        "reference_frequency_hz": float(reference_hz),
        keys.wrbm_reduction(reference_hz): harmonic_result.reduction_pct,
        keys.wrbm_p2p("open", reference_hz): harmonic_result.wrbm_p2p_open,
        keys.wrbm_p2p("closed", reference_hz): harmonic_result.wrbm_p2p_closed,
        "chirp_max_attenuation_db": chirp_result.max_attenuation_db,
        "chirp_max_attenuation_hz": chirp_result.max_attenuation_frequency_hz,
        "chirp_max_attenuation_raw_db": float(chirp_result.extremes["max_attenuation_raw_db"]),
        "open_loop_wrbm_peak_hz": chirp_result.open_loop_peak_hz,
        "rest_flap_offset_deg": float(np.rad2deg(rest_flap_offset(model, controller))),
    }, harmonic_result, chirp_result
