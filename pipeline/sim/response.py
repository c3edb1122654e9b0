"""Performance metrics of gust responses: peak-to-peak loads, attenuation spectra, control effort.

Pure functions on time histories (arrays in, numbers or arrays out), shared by verification, training metrics,
baselines and the wind-tunnel comparison so that every number in the project is computed the same way.

Peak-to-peak of a harmonic response
    The steady part only: the start-up transient is cut, the record is split into whole excitation cycles and
    the median of the per-cycle peak-to-peak values is taken (robust to noise and to a disturbed cycle). This
    is exactly the processing applied to wind-tunnel records (:func:`pipeline.sim.peak_to_peak.
    steady_peak_to_peak`), so simulation and measurement are compared like for like.

Chirp attenuation spectrum
    The closed-loop and open-loop runs see the same gust ``w``. For each the gust-to-WRBM frequency response is
    estimated with the H1 estimator ``H = S_wy / S_ww`` (Welch-averaged cross and auto spectra, Hann window,
    50 % overlap, 16.4 s segments: shorter ones smear a lightly damped resonance -- 8 s segments underestimate
    a 9.5 dB notch at 8.6 Hz by 1.1 dB, 16 s ones by 0.4 dB); the attenuation is ``20 log10 |H_closed / H_open|`` [dB] (negative = load reduced). H1 is
    unbiased by output noise uncorrelated with the gust (sensor noise fed through the controller), and the
    ratio cancels ``S_ww``. Only frequencies the chirp sweeps through (and where it carries energy) are used.
    The magnitude-squared coherence ``|S_wy|^2 / (S_ww S_yy)`` of each run says where the estimate is backed by
    the gust: where the closed-loop response is mostly noise or a self-sustained oscillation (a limit cycle of
    the nonlinear loop), it drops towards 0 and the ratio there means nothing. :meth:`AttenuationSpectrum.
    extremes` can skip such frequencies (``min_coherence``), so one spurious notch does not become the headline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

from pipeline.sim.peak_to_peak import reduction_pct, steady_peak_to_peak

__all__ = [
    "AttenuationSpectrum", "OPEN_LOOP_RANGE_DB", "attenuation_db", "chirp_attenuation_spectrum",
    "harmonic_peak_to_peak", "oscillation_statistics", "peak_to_peak", "reduction_pct", "rms", "rms_rate",
    "spectrum_extremes", "steady_peak_to_peak",
]


@dataclass(frozen=True)
class OscillationStatistics:
    """What a limit-cycle probe reads of a record that should be quiet (calm air, the tail after a gust).

    Arrays of the record's leading shape: ``std`` the standard deviation, ``high_frequency_rms`` the RMS of the
    content above ``high_pass_hz`` (an exact spectral split of the record, DC removed), both in the record's
    unit, and ``dominant_frequency_hz`` the frequency of the largest spectral line above ``min_frequency_hz``
    (what the loop oscillates at; NaN for a record that is identically constant).
    """

    std: np.ndarray
    high_frequency_rms: np.ndarray
    dominant_frequency_hz: np.ndarray


def oscillation_statistics(y: np.ndarray, dt: float, high_pass_hz: float,
                           min_frequency_hz: float = 0.5) -> OscillationStatistics:
    """:class:`OscillationStatistics` of records ``y`` (..., n_t) sampled at ``dt`` [s]. Parseval on the real FFT
    of the mean-free record: the band above ``high_pass_hz`` [Hz] carries that share of the variance (no
    filter transient, nothing removed that is not reported)."""
    y = np.asarray(y, dtype=float)
    x = y - y.mean(axis=-1, keepdims=True)
    n = x.shape[-1]
    spectrum = np.fft.rfft(x, axis=-1)
    f = np.fft.rfftfreq(n, dt)
    power = np.abs(spectrum) ** 2
    power[..., 1:] *= 2.0                                    # one-sided: every bin but DC (and Nyquist) twice
    if n % 2 == 0:
        power[..., -1] /= 2.0
    power /= n * n
    high = np.sqrt(power[..., f > high_pass_hz].sum(axis=-1))
    searched = f >= min_frequency_hz
    peak = np.argmax(power[..., searched], axis=-1)
    dominant = np.where(power[..., searched].max(axis=-1) > 0, f[searched][peak], np.nan)
    return OscillationStatistics(std=x.std(axis=-1), high_frequency_rms=high, dominant_frequency_hz=dominant)


def harmonic_peak_to_peak(y: np.ndarray, dt: float, frequency_hz: float, transient_s: float = 2.0,
                          lowpass_factor: float = 0.0) -> np.ndarray:
    """Steady per-cycle median peak-to-peak of harmonic responses ``y`` (..., n_t); returns shape (...).
    Unfiltered unless ``lowpass_factor`` > 0 (:func:`pipeline.sim.peak_to_peak.steady_peak_to_peak`)."""
    y = np.asarray(y, dtype=float)
    flat = y.reshape(-1, y.shape[-1])
    values = [steady_peak_to_peak(row, 1.0 / dt, frequency_hz, transient_s=transient_s,
                                  lowpass_factor=lowpass_factor) for row in flat]
    return np.asarray(values).reshape(y.shape[:-1])


def peak_to_peak(y: np.ndarray) -> np.ndarray:
    """Peak-to-peak (max - min) along the last axis, e.g. of a discrete-gust response (..., n_t) -> (...)."""
    return np.ptp(np.asarray(y, dtype=float), axis=-1)


def attenuation_db(closed_loop, open_loop):
    """Closed/open amplitude ratio in dB, ``20 log10(closed / open)``: negative means the load is reduced."""
    return 20.0 * np.log10(np.asarray(closed_loop, dtype=float) / np.asarray(open_loop, dtype=float))


def rms(y: np.ndarray) -> np.ndarray:
    """Root mean square along the last axis, (..., n_t) -> (...)."""
    y = np.asarray(y, dtype=float)
    return np.sqrt(np.mean(y**2, axis=-1))


def rms_rate(y: np.ndarray, dt: float) -> np.ndarray:
    """RMS of the backward-difference rate of ``y`` (..., n_t) sampled at ``dt`` [s]; units of ``y`` per s."""
    return rms(np.diff(np.asarray(y, dtype=float), axis=-1) / dt)


OPEN_LOOP_RANGE_DB = 20.0
"""The amplification counts only where the open-loop response is within this many dB of its in-band peak."""


@dataclass(frozen=True)
class AttenuationSpectrum:
    """Closed/open WRBM ratio over frequency, from one chirp.

    Shapes: ``frequency_hz`` (n_f,); ``attenuation_db`` (..., n_f) [dB]; ``open_loop_gain`` (n_f,) or
    (..., n_f), ``|H_open|`` [response units per rad]; ``coherence_open``, ``coherence_closed`` (..., n_f) [-]
    (None when not estimated).
    """

    frequency_hz: np.ndarray
    attenuation_db: np.ndarray
    open_loop_gain: np.ndarray | None = None
    coherence_open: np.ndarray | None = None
    coherence_closed: np.ndarray | None = None

    def extremes(self, band_hz: tuple[float, float] | None = None, min_coherence: float = 0.0,
                 open_loop_range_db: float | None = OPEN_LOOP_RANGE_DB) -> dict[str, float]:
        """Largest attenuation and largest amplification in ``band_hz`` (1-D spectra only), see
        :func:`spectrum_extremes`. Frequencies where the open- or closed-loop coherence is below
        ``min_coherence`` are left out (all are used at 0)."""
        f, db = self.frequency_hz, np.asarray(self.attenuation_db)
        if db.ndim != 1:
            raise ValueError("extremes() needs a single spectrum")
        valid = np.ones_like(f, dtype=bool)
        if min_coherence > 0.0:
            if self.coherence_open is None or self.coherence_closed is None:
                raise ValueError("min_coherence needs a spectrum with coherence estimates")
            valid &= (self.coherence_open >= min_coherence) & (self.coherence_closed >= min_coherence)
        return spectrum_extremes(f, db, self.open_loop_gain, band_hz, valid, open_loop_range_db)


def spectrum_extremes(frequency_hz: np.ndarray, ratio_db: np.ndarray, open_loop_gain: np.ndarray | None = None,
                      band_hz: tuple[float, float] | None = None, valid: np.ndarray | None = None,
                      open_loop_range_db: float | None = OPEN_LOOP_RANGE_DB) -> dict[str, float]:
    """Largest attenuation and amplification of a closed/open ratio spectrum ``ratio_db`` (n_f,) [dB].

    ``max_attenuation_db`` is the largest load reduction as a positive number of dB (``-min`` of the ratio),
    ``max_amplification_db`` the largest ratio in dB (positive where the controller amplifies, negative when it
    attenuates everywhere) -- both counted only where the open-loop response ``open_loop_gain`` (n_f,) lies
    within ``open_loop_range_db`` of its in-band peak: a ratio over a deep notch of the open-loop response is a
    large number about a negligible load (the damper showed 45 dB over the 50 m/s notch at 17.6 Hz; a training
    chirp read 26.6 dB of "attenuation" at 11.9 Hz where the open loop was 1 % of its peak).
    ``max_attenuation_raw_db`` and ``max_amplification_raw_db`` are the ungated extremes, reported beside them. Each comes with its frequency [Hz]; NaN where no
    frequency qualifies. ``valid`` (n_f,) bool: frequencies usable at all (e.g. coherent).
    """
    f, db = np.asarray(frequency_hz, dtype=float), np.asarray(ratio_db, dtype=float)
    inside = np.ones_like(f, dtype=bool) if band_hz is None else (f >= band_hz[0]) & (f <= band_hz[1])
    if valid is not None:
        inside &= np.asarray(valid, dtype=bool)
    nan = float("nan")
    result = dict.fromkeys(["max_attenuation_db", "max_attenuation_frequency_hz", "max_attenuation_raw_db",
                            "max_attenuation_raw_frequency_hz", "max_amplification_db",
                            "max_amplification_frequency_hz", "max_amplification_raw_db",
                            "max_amplification_raw_frequency_hz"], nan)
    if not inside.any():
        return result
    i_min = np.flatnonzero(inside)[int(np.argmin(db[inside]))]
    i_raw = np.flatnonzero(inside)[int(np.argmax(db[inside]))]
    result.update(max_attenuation_raw_db=float(-db[i_min]), max_attenuation_raw_frequency_hz=float(f[i_min]),
                  max_amplification_raw_db=float(db[i_raw]), max_amplification_raw_frequency_hz=float(f[i_raw]))
    gated = inside
    if open_loop_gain is not None and open_loop_range_db is not None:
        with np.errstate(divide="ignore"):
            open_db = 20.0 * np.log10(np.abs(np.asarray(open_loop_gain, dtype=float)))
        gated = inside & (open_db >= open_db[inside].max() - open_loop_range_db)
    i_att = np.flatnonzero(gated)[int(np.argmin(db[gated]))]
    i_amp = np.flatnonzero(gated)[int(np.argmax(db[gated]))]
    result.update(max_attenuation_db=float(-db[i_att]), max_attenuation_frequency_hz=float(f[i_att]),
                  max_amplification_db=float(db[i_amp]), max_amplification_frequency_hz=float(f[i_amp]))
    return result


def chirp_attenuation_spectrum(gust: np.ndarray, open_loop: np.ndarray, closed_loop: np.ndarray, dt: float,
                               band_hz: tuple[float, float], segment_s: float = 16.384,
                               min_relative_input_power: float = 1e-3) -> AttenuationSpectrum:
    """WRBM attenuation spectrum from chirp time histories (H1 ratio, see the module docstring).

    Parameters
    ----------
    gust : (n_t,) gust angle [rad] shared by both runs.
    open_loop, closed_loop : (..., n_t) responses (e.g. WRBM [N m]); leading axes are kept.
    dt : sample time [s].
    band_hz : (f_low, f_high) frequencies to report, normally inside the chirp's sweep.
    segment_s : Welch segment length [s]; sets the resolution ``1 / segment_s``.
    min_relative_input_power : frequencies where ``S_ww`` is below this fraction of its in-band median are
        dropped (the estimate is meaningless where the gust carries no energy).
    """
    fs = 1.0 / dt
    nperseg = min(int(round(segment_s * fs)), np.asarray(gust).shape[-1])
    kwargs = dict(fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend=False, axis=-1)
    f, s_ww = sps.welch(gust, **kwargs)
    inside = (f >= band_hz[0]) & (f <= band_hz[1])
    energetic = s_ww >= min_relative_input_power * np.median(s_ww[inside])
    keep = inside & energetic
    s_ww = s_ww[keep]

    def cross_and_coherence(y):
        _, s_wy = sps.csd(gust, y, **kwargs)
        _, s_yy = sps.welch(y, **kwargs)
        s_wy, s_yy = s_wy[..., keep], s_yy[..., keep]
        with np.errstate(invalid="ignore", divide="ignore"):
            coherence = np.where(s_yy > 0, np.abs(s_wy) ** 2 / (s_ww * s_yy), 0.0)
        return s_wy, coherence

    s_wy_open, coherence_open = cross_and_coherence(open_loop)
    s_wy_closed, coherence_closed = cross_and_coherence(closed_loop)
    return AttenuationSpectrum(frequency_hz=f[keep], attenuation_db=attenuation_db(np.abs(s_wy_closed),
                                                                                   np.abs(s_wy_open)),
                               open_loop_gain=np.abs(s_wy_open) / s_ww, coherence_open=coherence_open,
                               coherence_closed=coherence_closed)
