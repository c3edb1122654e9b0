"""Metrics against signals whose answer is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.model.toy import toy_ase_model
from pipeline.sim.engine import simulate
from pipeline.sim.response import (AttenuationSpectrum, attenuation_db, chirp_attenuation_spectrum, harmonic_peak_to_peak, peak_to_peak, rms, rms_rate)

DT = 1e-3


def chirp(f0=0.1, f1=25.0, sweep_s=50.0, duration_s=55.0, amplitude=np.deg2rad(1.0)):
    t = np.arange(int(round(duration_s / DT)) + 1) * DT
    phase = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / sweep_s * t**2)
    return np.where(t <= sweep_s, amplitude * np.sin(phase), 0.0)


def test_harmonic_peak_to_peak_ignores_transient_and_noise():
    rng = np.random.default_rng(1)
    t = np.arange(0, 10, DT)
    y = 3.0 * np.sin(2 * np.pi * 8.6 * t) + 20 * np.exp(-t / 0.3) + 0.3 * rng.standard_normal(t.size)
    # unfiltered (the default): the noise's extremes ride on every cycle, so the value exceeds the sine's 6.0
    # by about the noise's peak spread -- nothing is hidden
    p2p = harmonic_peak_to_peak(np.stack([y, 2 * y]), DT, 8.6)
    assert 6.3 < p2p[0] < 7.5 and p2p[1] == pytest.approx(2 * p2p[0], rel=1e-12)
    # filtered at 4 x 8.6 Hz: the fundamental's 6.0, beside the residual the filter removed (the 0.3 noise)
    filtered = harmonic_peak_to_peak(np.stack([y, 2 * y]), DT, 8.6, lowpass_factor=4.0)
    np.testing.assert_allclose(filtered, [6.0, 12.0], rtol=0.03)
    from pipeline.sim.peak_to_peak import filter_residual_rms

    assert filter_residual_rms(y, 1 / DT, 8.6) == pytest.approx(0.3 * np.sqrt(1 - 4 * 8.6 / 500), rel=0.1)


def test_rms_and_rate_of_a_sine():
    t = np.arange(0, 2, DT)
    w = 2 * np.pi * 5.0
    y = 0.1 * np.sin(w * t)
    assert rms(y) == pytest.approx(0.1 / np.sqrt(2), rel=1e-3)
    assert rms_rate(y, DT) == pytest.approx(0.1 * w / np.sqrt(2), rel=1e-3)
    assert peak_to_peak(y) == pytest.approx(0.2, rel=1e-4)


def test_attenuation_db_sign_convention():
    assert attenuation_db(1.0, 10.0) == pytest.approx(-20.0)
    assert attenuation_db(2.0, 1.0) == pytest.approx(6.0206, rel=1e-4)


def test_chirp_spectrum_of_a_constant_gain_is_flat():
    w = chirp()
    y = np.sin(np.cumsum(w)) + w  # any response; the closed loop is exactly half of it
    spec = chirp_attenuation_spectrum(w, y, 0.5 * y, DT, band_hz=(1.0, 24.0))
    np.testing.assert_allclose(spec.attenuation_db, 20 * np.log10(0.5), atol=1e-9)


def test_chirp_spectrum_matches_the_exact_frequency_response_ratio():
    # "Open loop": the toy wing. "Closed loop": the same wing with three times the damping of mode 1.
    # The estimated ratio must follow the exact ratio of the two gust->WRBM frequency responses.
    open_model = toy_ase_model(n_modes=1, damping=(0.03,))
    damped_model = toy_ase_model(n_modes=1, damping=(0.09,))
    w = chirp()
    y_open = simulate(open_model, None, w).output("Mx")[0]
    y_damped = simulate(damped_model, None, w).output("Mx")[0]
    spec = chirp_attenuation_spectrum(w, y_open, y_damped, DT, band_hz=(2.0, 20.0))
    exact = (np.abs(damped_model.frequency_response(spec.frequency_hz, ["gust_angle"], ["Mx"], discrete=True))
             / np.abs(open_model.frequency_response(spec.frequency_hz, ["gust_angle"], ["Mx"], discrete=True)))
    exact_db = 20 * np.log10(exact[:, 0, 0])
    np.testing.assert_allclose(spec.attenuation_db, exact_db, atol=0.6)
    extremes = spec.extremes()
    assert extremes["max_attenuation_db"] == pytest.approx(20 * np.log10(3.0), abs=0.6)
    assert extremes["max_attenuation_frequency_hz"] == pytest.approx(8.6, abs=0.3)
    # the open-loop gain estimate follows |H_open| itself, and noise-free responses are fully coherent
    exact_open = np.abs(open_model.frequency_response(spec.frequency_hz, ["gust_angle"], ["Mx"], discrete=True))
    np.testing.assert_allclose(20 * np.log10(spec.open_loop_gain / exact_open[:, 0, 0]), 0.0, atol=0.6)
    assert spec.coherence_open.min() > 0.99 and spec.coherence_closed.min() > 0.99


def test_coherence_gate_skips_frequencies_dominated_by_noise():
    # Closed loop: a tenth of the open-loop response plus noise above 21 Hz that is uncorrelated with the gust
    # (as sensor noise or a limit cycle fed through the controller). Above 20 Hz the ratio means nothing.
    w = chirp()
    y_open = simulate(toy_ase_model(n_modes=1), None, w).output("Mx")[0]
    spectrum = np.fft.rfft(np.random.default_rng(3).standard_normal(w.size))
    spectrum[np.fft.rfftfreq(w.size, DT) < 21.0] = 0.0          # noise above 21 Hz only
    noise = np.fft.irfft(spectrum, w.size) * 3.0 * np.abs(y_open).max()
    spec = chirp_attenuation_spectrum(w, y_open, 0.1 * y_open + noise, DT, band_hz=(2.0, 24.0))
    f = spec.frequency_hz
    # with ~6 Welch averages the coherence of pure noise scatters around 1/6
    assert np.median(spec.coherence_closed[f > 22.0]) < 0.3 and spec.coherence_closed[f > 22.0].max() < 0.8
    assert spec.coherence_closed[f < 20.0].min() > 0.99
    assert spec.coherence_open[f < 19.0].min() > 0.99
    ungated, gated = spec.extremes(open_loop_range_db=None), spec.extremes(min_coherence=0.8)
    assert ungated["max_amplification_frequency_hz"] > 20.0 and ungated["max_amplification_db"] > -15.0
    assert gated["max_amplification_db"] == pytest.approx(-20.0, abs=0.5)
    assert gated["max_attenuation_db"] == pytest.approx(20.0, abs=0.5)
    assert gated["max_amplification_frequency_hz"] < 21.5 and gated["max_attenuation_frequency_hz"] < 21.5


def test_extremes_report_attenuation_positive_and_amplification_signed():
    spec = AttenuationSpectrum(frequency_hz=np.array([1.0, 2.0, 3.0, 4.0]),
                               attenuation_db=np.array([0.5, -18.0, 2.0, 7.0]))
    ext = spec.extremes(band_hz=(1.0, 3.5))
    assert ext == {"max_attenuation_db": 18.0, "max_attenuation_frequency_hz": 2.0,
                   "max_attenuation_raw_db": 18.0, "max_attenuation_raw_frequency_hz": 2.0,
                   "max_amplification_db": 2.0, "max_amplification_frequency_hz": 3.0,
                   "max_amplification_raw_db": 2.0, "max_amplification_raw_frequency_hz": 3.0}


def test_amplification_counts_only_where_the_open_loop_response_matters():
    """A closed/open ratio of +30 dB over a 40 dB-deep open-loop notch is reported raw, not as the amplification;
    the gated amplification is the +3 dB where the open loop is within 20 dB of its peak."""
    from pipeline.sim.response import spectrum_extremes

    f = np.linspace(1.0, 20.0, 191)
    open_gain = np.where(np.abs(f - 17.0) < 0.3, 1e-2, 1.0)      # a 40 dB notch at 17 Hz
    ratio_db = np.where(np.abs(f - 17.0) < 0.3, 30.0, np.where(np.abs(f - 12.0) < 0.3, 3.0, -10.0))
    ratio_db[np.argmin(np.abs(f - 8.6))] = -18.0
    ext = spectrum_extremes(f, ratio_db, open_gain)
    assert ext["max_amplification_db"] == 3.0 and abs(ext["max_amplification_frequency_hz"] - 12.0) < 0.3
    assert ext["max_amplification_raw_db"] == 30.0 and abs(ext["max_amplification_raw_frequency_hz"] - 17.0) < 0.3
    assert ext["max_attenuation_db"] == 18.0


def test_attenuation_counts_only_where_the_open_loop_response_matters():
    """Issue 20: a training chirp read 26.6 dB at 11.9 Hz where the open loop was 1 % of its peak; the gated
    attenuation is that near the peak, the raw one is reported beside it."""
    from pipeline.sim.response import spectrum_extremes

    f = np.linspace(1.0, 20.0, 191)
    open_gain = np.where(np.abs(f - 11.9) < 0.3, 1e-2, 1.0)
    ratio_db = np.where(np.abs(f - 11.9) < 0.3, -26.6, -3.0)
    ratio_db[np.argmin(np.abs(f - 8.6))] = -15.0
    ext = spectrum_extremes(f, ratio_db, open_gain)
    assert ext["max_attenuation_db"] == 15.0 and abs(ext["max_attenuation_frequency_hz"] - 8.6) < 0.1
    assert ext["max_attenuation_raw_db"] == 26.6 and abs(ext["max_attenuation_raw_frequency_hz"] - 11.9) < 0.3
    ungated = spectrum_extremes(f, ratio_db, open_gain, open_loop_range_db=None)
    assert ungated["max_attenuation_db"] == 26.6


def test_amplification_ungated():
    from pipeline.sim.response import spectrum_extremes

    f = np.linspace(1.0, 20.0, 191)
    open_gain = np.where(np.abs(f - 17.0) < 0.3, 1e-2, 1.0)
    ratio_db = np.where(np.abs(f - 17.0) < 0.3, 30.0, -10.0)
    ungated = spectrum_extremes(f, ratio_db, open_gain, open_loop_range_db=None)
    assert ungated["max_amplification_db"] == 30.0
