"""The one first-bending-frequency search (pipeline.model.responses), used by the model metrics, the reference
frequency, the baselines and the comparison."""

import dataclasses

import numpy as np
import pytest

from pipeline.model.responses import first_bending_frequency, gust_to_wrbm_frf, reference_frequency
from pipeline.model.toy import toy_ase_model


def _peak_hz(f_n: float, zeta: float) -> float:
    """Peak of |displacement / force| of one damped mode [Hz]: f_n sqrt(1 - 2 zeta^2)."""
    return f_n * np.sqrt(1.0 - 2.0 * zeta**2)


@pytest.mark.parametrize("f1", [5.3, 8.6, 12.0])
def test_finds_the_toy_models_first_bending_mode_in_any_band(f1):
    """The toy's WRBM reads its first mode: the peak is the largest |H| of a 1e-6 Hz grid to 2e-6 Hz, the
    analytic peak of the mode to 1e-3 Hz, far from the second mode (3.5 f1) and independent of the 8.6 Hz
    default wing; every band that holds it gives the same number, bit for bit (issue 22: the model metrics'
    2-20 Hz and the baselines' 4-15 Hz grids gave 8.6093 and 8.6100 Hz for the demonstrator)."""
    model = toy_ase_model(freqs_hz=(f1, 3.5 * f1), damping=(0.04, 0.03))
    found = first_bending_frequency(model)                                    # model metrics: 2-20 Hz
    dense = np.arange(found - 2e-3, found + 2e-3, 1e-6)
    truth = dense[np.argmax(np.abs(gust_to_wrbm_frf(model, dense)))]
    assert abs(found - truth) <= 2e-6
    assert found == pytest.approx(_peak_hz(f1, 0.04), abs=1e-3)
    for band in ((4.0, 15.0), (0.5 * f1, 1.5 * f1), (f1 - 0.3, f1 + 0.2)):   # the baselines' band, others
        assert first_bending_frequency(model, band) == found


def test_finds_the_largest_wrbm_peak_not_a_higher_mode():
    """A toy whose WRBM also sees the second mode (as a wing's does): the search returns the first bending
    peak, not the second mode inside the band, and a band holding only the second mode finds that one."""
    model = toy_ase_model(freqs_hz=(6.0, 14.0), damping=(0.04, 0.03), gust_force=(60.0, 60.0))
    iq2 = model.states.index("q02")
    C = model.C.copy()
    C[model.outputs.index("Mx"), iq2] = 0.5 * C[model.outputs.index("Mx"), model.states.index("q01")]
    model = dataclasses.replace(model, C=C)
    assert first_bending_frequency(model) == pytest.approx(_peak_hz(6.0, 0.04), abs=0.02)
    assert first_bending_frequency(model, (10.0, 20.0)) == pytest.approx(14.0, abs=0.05)


def test_reference_frequency_is_the_first_bending_rounded():
    model = toy_ase_model(freqs_hz=(7.93, 30.0))
    assert reference_frequency(model) == pytest.approx(7.9)
    assert reference_frequency(model, configured_hz=8.6) == 8.6


def test_rejects_a_band_that_is_not_increasing():
    with pytest.raises(ValueError, match="band_hz"):
        first_bending_frequency(toy_ase_model(), (15.0, 4.0))
