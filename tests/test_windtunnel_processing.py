"""Peak-to-peak processing of harmonic records, checked on signals with known amplitude."""

import numpy as np
import pytest

from pipeline.sim.peak_to_peak import (RepeatStatistics, interval_peak_to_peak, reduction_pct, steady_peak_to_peak, windowed_peak_to_peak)


def _record(amplitude, frequency, fs=1000.0, duration=8.0, noise=0.0, transient=0.0, seed=0, spikes=0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * fs)) / fs
    x = amplitude * np.sin(2 * np.pi * frequency * t + 0.3)
    # start-up transient: a decaying oscillation near the first bending mode, much larger than the steady part
    x += transient * np.exp(-t / 0.4) * np.sin(2 * np.pi * 8.7 * t)
    x += noise * rng.standard_normal(t.size)
    if spikes:
        x[rng.integers(int(3 * fs), t.size, spikes)] += 10 * amplitude
    return x, fs


@pytest.mark.parametrize("frequency", [5.0, 8.6, 12.7, 14.0])
def test_known_amplitude_with_noise_and_transient_within_two_percent(frequency):
    amplitude = 30.0  # p2p 60 N m, the closed-loop level, where noise matters most
    x, fs = _record(amplitude, frequency, noise=3.0, transient=150.0)
    # the filtered estimate of the fundamental (lowpass at 4 f) recovers the amplitude; the unfiltered default
    # keeps the noise's extremes in every cycle (nothing hidden), and the residual says what the filter removed
    p2p = steady_peak_to_peak(x, fs, frequency, transient_s=2.5, lowpass_factor=4.0)
    assert p2p == pytest.approx(2 * amplitude, rel=0.02)
    assert steady_peak_to_peak(x, fs, frequency, transient_s=2.5) > p2p
    from pipeline.sim.peak_to_peak import filter_residual_rms

    assert 1.0 < filter_residual_rms(x, fs, frequency, transient_s=2.5) < 3.0


def test_raw_maximum_minus_minimum_would_fail_the_same_signal():
    """The check above is not trivial: the plain ptp of the whole record is far off."""
    x, fs = _record(30.0, 8.6, noise=3.0, transient=150.0)
    assert abs(np.ptp(x) / 60.0 - 1) > 0.5


def test_isolated_spikes_do_not_move_the_median():
    x, fs = _record(80.0, 8.6, noise=1.0, spikes=3)
    assert steady_peak_to_peak(x, fs, 8.6, transient_s=1.0) == pytest.approx(160.0, rel=0.02)


def test_too_short_steady_part_raises():
    x, fs = _record(1.0, 5.0, duration=2.5)
    with pytest.raises(ValueError):
        steady_peak_to_peak(x, fs, 5.0, transient_s=2.0)


def test_repeat_statistics_and_reduction():
    stats = RepeatStatistics.of([160.0, 170.0])
    assert stats.mean == 165.0 and stats.n == 2
    assert stats.std == pytest.approx(np.std([160.0, 170.0], ddof=1))
    assert RepeatStatistics.of([5.0]).std == 0.0
    assert reduction_pct(165.0, 57.75) == pytest.approx(65.0)


def test_envelope_and_interval_follow_an_amplitude_step():
    fs, f = 1000.0, 8.6
    t = np.arange(int(20 * fs)) / fs
    amplitude = np.where(t < 10, 80.0, 30.0)
    x = amplitude * np.sin(2 * np.pi * f * t)
    centres, p2p = windowed_peak_to_peak(t, x, f)
    assert np.all(np.isclose(p2p[centres < 9.5], 160.0, rtol=0.01))
    assert np.all(np.isclose(p2p[centres > 10.5], 60.0, rtol=0.01))
    assert interval_peak_to_peak(t, x, f, 10.0, 20.0) == pytest.approx(60.0, rel=0.01)
