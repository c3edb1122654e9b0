"""The truth plant's model-form differences, checked against the physics they claim to change."""

import numpy as np
import pytest

from pipeline.model.toy import toy_ase_model
from pipeline.windtunnel.truth import (accelerometer_qdd_gain, cantilever_first_bending_shape, generator_amplitude,
                                       perturb_structure, scale_gust_input, spanwise_gust_factor,
                                       wind_off_mode_frequencies)


def _peak(model, output="Mx"):
    f = np.linspace(6.0, 12.0, 6001)
    h = np.abs(model.frequency_response(f, ["gust_angle"], [output])[:, 0, 0])
    return f[np.argmax(h)], h.max()


def test_stiffness_scale_moves_the_resonance_by_its_square_root():
    model = toy_ase_model(n_modes=1)
    omega = wind_off_mode_frequencies(model)
    stiff = perturb_structure(model, 1.04, 0.0, omega)
    f0, _ = _peak(model)
    f1, _ = _peak(stiff)
    assert f1 / f0 == pytest.approx(np.sqrt(1.04), rel=2e-4)


def test_added_damping_lowers_the_peak_as_a_single_mode_does():
    model = toy_ase_model(n_modes=1, damping=(0.04,))
    damped = perturb_structure(model, 1.0, 0.01, wind_off_mode_frequencies(model))
    _, h0 = _peak(model)
    _, h1 = _peak(damped)
    # single mode, displacement output: peak ~ 1 / (2 zeta sqrt(1 - zeta^2))
    expected = (0.04 * np.sqrt(1 - 0.04**2)) / (0.05 * np.sqrt(1 - 0.05**2))
    assert h1 / h0 == pytest.approx(expected, rel=1e-3)


def test_accelerometers_follow_the_perturbed_modal_accelerations():
    model = toy_ase_model()
    stiff = perturb_structure(model, 1.05, 0.003, wind_off_mode_frequencies(model))
    gain = accelerometer_qdd_gain(model)
    iqdd = [stiff.outputs.index(n) for n in ("qdd01", "qdd02")]
    iacc = stiff.outputs.index("acc_5a")
    # acc = T qdd must still hold in the perturbed model, for every state and input
    np.testing.assert_allclose(stiff.C[iacc], gain[iacc] @ stiff.C[iqdd], atol=1e-9)
    iqd = [stiff.states.index(n) for n in ("qd01", "qd02")]
    np.testing.assert_allclose(stiff.C[iqdd], stiff.A[iqd], atol=1e-12)
    # and the discrete model is the ZOH of the perturbed continuous one (not the old Ad)
    assert not np.allclose(stiff.Ad, model.Ad)


def test_gust_column_scaling_scales_the_gust_response_only():
    model = toy_ase_model()
    scaled = scale_gust_input(model, 0.9)
    f = np.array([8.6])
    ratio = (scaled.frequency_response(f, ["gust_angle"], ["Mx"]) / model.frequency_response(f, ["gust_angle"], ["Mx"]))
    assert abs(ratio[0, 0, 0]) == pytest.approx(0.9)
    flap = scaled.frequency_response(f, ["flap4_cmd"], ["Mx"]) / model.frequency_response(f, ["flap4_cmd"], ["Mx"])
    assert abs(flap[0, 0, 0]) == pytest.approx(1.0)


def test_spanwise_factor_limits_and_mode_shape():
    assert spanwise_gust_factor(1.0) == pytest.approx(1.0)
    phi = cantilever_first_bending_shape(np.array([0.0, 1.0]))
    assert phi[0] == pytest.approx(0.0, abs=1e-12) and phi[1] == pytest.approx(1.0)
    # a field that weakens towards the tip reduces the effective gust, more than the span average would
    # (the first mode weights the outer span)
    kappa = spanwise_gust_factor(0.8, exponent=2.0)
    span_average = 1 - 0.2 / 3
    assert kappa < span_average < 1.0


def test_generator_amplitude_law():
    assert generator_amplitude(1.0, 8.6, 8.6, 0.3) == pytest.approx(1.0)
    assert generator_amplitude(1.0, 17.2, 8.6, 0.5) == pytest.approx(2**-0.5)


def test_the_tunnel_refuses_an_unstable_truth_plant():
    from omegaconf import OmegaConf

    from pipeline.config import compose_config
    from pipeline.io.errors import ConfigError
    from pipeline.windtunnel.virtual import build_truth_model

    wt = compose_config().windtunnel
    with pytest.raises(ValueError, match="unstable"):   # a negatively damped first mode the +0.4 % cannot mend
        build_truth_model(toy_ase_model(damping=(-0.01, 0.03)), wt, None)
    truth, record = build_truth_model(toy_ase_model(), wt, None)
    assert record["stiffness_scale"] == wt.truth.structure.stiffness_scale
    # negative added damping is the schema's to refuse, also in a config changed after loading
    OmegaConf.update(wt, "truth.structure.damping_ratio_add", -0.2)
    with pytest.raises(ConfigError) as err:
        build_truth_model(toy_ase_model(), wt, None)
    assert err.value.source == "windtunnel.truth.structure.damping_ratio_add"


def _with_sensor_filters(model):
    """``model`` with the accelerometers' anti-aliasing filter, as the assemble stage builds it."""
    from dataclasses import replace

    from pipeline.io.ase_model import discretise_zoh
    from pipeline.model.sensors import SensorFilter, append_output_filters

    parts = dict(A=model.A, B=model.B, C=model.C, D=model.D, states=model.states,
                 state_groups=model.state_groups, outputs=model.outputs)
    acc = [n for n in model.outputs if n.startswith("acc_")]
    sensor_filter = SensorFilter(2, 100.0)
    parts = append_output_filters(parts, acc, sensor_filter)
    Ad, Bd = discretise_zoh(parts["A"], parts["B"], model.dt)
    return replace(model, **parts, Ad=Ad, Bd=Bd), sensor_filter


def test_filtered_accelerometers_follow_the_perturbed_structure():
    model = toy_ase_model()
    filtered, sensor_filter = _with_sensor_filters(model)
    omega = wind_off_mode_frequencies(model)
    stiff = perturb_structure(model, 1.05, 0.003, omega)
    stiff_filtered = perturb_structure(filtered, 1.05, 0.003, omega)
    f = np.array([3.0, 8.6, 9.0, 30.0])
    inputs = ["gust_angle", "flap4_cmd"]
    expected = stiff.frequency_response(f, inputs, ["acc_5a"]) * sensor_filter.frequency_response(f)[:, None, None]
    np.testing.assert_allclose(stiff_filtered.frequency_response(f, inputs, ["acc_5a"]), expected, rtol=1e-8)
    np.testing.assert_allclose(stiff_filtered.frequency_response(f, inputs, ["Mx"]),
                               stiff.frequency_response(f, inputs, ["Mx"]), rtol=1e-8)
