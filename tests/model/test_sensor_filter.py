"""The accelerometers' anti-aliasing low-pass: analytic Butterworth response, and in the assembled model exactly
the unfiltered accelerations times that response (continuous), sampled after the filter (discrete)."""

import numpy as np
import pytest

from pipeline.config import compose_config
from pipeline.io.errors import ConfigError
from pipeline.model.assemble import sensor_filter_from_config
from pipeline.model.assembly import ase_state_space
from pipeline.model.sensors import SENSOR_FILTER_GROUP, SensorFilter

FILTER = SensorFilter(order=2, cutoff_hz=100.0)


def test_butterworth_gain_and_phase():
    f = np.array([0.0, 8.6, 100.0, 300.0])
    H = FILTER.frequency_response(f)
    assert abs(H[0]) == pytest.approx(1.0, abs=1e-12)
    assert 20 * np.log10(abs(H[2])) == pytest.approx(-3.0103, abs=1e-3)  # -3 dB at the cutoff
    assert 20 * np.log10(abs(H[3])) == pytest.approx(-10 * np.log10(1 + 3.0**4), abs=1e-9)  # |H|^2 = 1/(1+(f/fc)^4)
    # second-order Butterworth: phase = -atan2(sqrt(2) r, 1 - r^2), r = f / fc; ~7 deg lag at 8.6 Hz
    r = 8.6 / 100.0
    assert np.angle(H[1]) == pytest.approx(-np.arctan2(np.sqrt(2) * r, 1 - r**2), abs=1e-12)
    assert np.rad2deg(-np.angle(H[1])) == pytest.approx(7.0, abs=0.1)


@pytest.fixture(scope="module")
def filtered_and_plain(coarse_raw, coarse_fit):
    fit = coarse_fit[1]
    return (ase_state_space(coarse_raw, fit, 30.0, 1.2, 0.011, 1e-3, FILTER),
            ase_state_space(coarse_raw, fit, 30.0, 1.2, 0.011, 1e-3))


def test_filtered_model_is_plain_model_times_filter(filtered_and_plain):
    filtered, plain = filtered_and_plain
    acc = [name for name in plain.outputs if name.startswith("acc_")]
    others = ["Mx", "flap4"] if "Mx" in plain.outputs else ["flap4"]
    assert filtered.n_states == plain.n_states + 2 * len(acc)
    assert filtered.state_groups.count(SENSOR_FILTER_GROUP) == 2 * len(acc)
    f = np.array([1.0, 8.6, 40.0, 150.0, 400.0])
    inputs = list(plain.inputs)
    H_f = filtered.frequency_response(f, inputs, acc)
    H_p = plain.frequency_response(f, inputs, acc)
    expected = H_p * FILTER.frequency_response(f)[:, None, None]
    np.testing.assert_allclose(H_f, expected, rtol=1e-7, atol=1e-9 * np.abs(H_p).max())
    # loads and flap deflections are not filtered
    np.testing.assert_allclose(filtered.frequency_response(f, inputs, others),
                               plain.frequency_response(f, inputs, others), rtol=1e-7)
    # the filtered accelerations have no direct feed-through: a flap command cannot reach the sampled
    # accelerometer signal within the same sample
    assert np.abs(filtered.D[np.atleast_1d(filtered.output_index(acc))]).max() == 0.0


def test_discrete_filtered_accelerations_follow_the_continuous_ones(filtered_and_plain):
    filtered, _ = filtered_and_plain
    f = np.array([2.0, 8.6, 20.0])
    inputs, acc = ["flap4_cmd"], ["acc_5a"]
    H_c = filtered.frequency_response(f, inputs, acc)
    H_d = filtered.frequency_response(f, inputs, acc, discrete=True)
    # ZOH sampling of a strictly proper system: discrete = continuous within the hold's half-sample delay
    hold = np.exp(-1j * np.pi * f * filtered.dt)[:, None, None] * np.sinc(f * filtered.dt)[:, None, None]
    np.testing.assert_allclose(H_d, H_c * hold, rtol=0.02)


@pytest.mark.parametrize("override, key", [
    ("model.sensor_filter.order=0", "model.sensor_filter.order"),
    ("model.sensor_filter.cutoff_hz=600.0", "model.sensor_filter.cutoff_hz"),
])
def test_bad_sensor_filter_config_names_the_key(override, key):
    with pytest.raises(ConfigError) as excinfo:
        sensor_filter_from_config(compose_config([override]).model)
    assert key in str(excinfo.value)


def test_sensor_filter_can_be_switched_off():
    assert sensor_filter_from_config(compose_config(["model.sensor_filter=null"]).model) is None
    assert sensor_filter_from_config(compose_config().model) == FILTER
