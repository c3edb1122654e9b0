"""The stability analysis cannot say the wrong thing (issue 14, findings 3 and 4).

Synthetic systems with known roots test each rule on its own; the HALE-like wing (undamped, with an in-plane
mode that no aerodynamics touch) and the coarse demonstrator with its stiffness removed test the whole chain.
"""

import numpy as np
import pytest

from pipeline.io.raw_matrices import RawMatrices
from pipeline.model.assembly import aeroelastic_system_matrix, fit_aerodynamics, generalised_aero_forces
from pipeline.model.flutter import analyse_stability
from pipeline.model.raw_matrices import raw_matrices
from pipeline.model.rfa import default_lag_poles
from pipeline.model.stability import stability_analysis, wind_off_modes
from pipeline.model.wing import wing_from_config

from .wings import uniform_wing_config


def oscillators(omega_of_U, zeta_of_U, coupling=None):
    """State matrix [q, q'] of uncoupled unit-mass oscillators with frequencies and damping ratios given as
    functions of the airspeed (the shape the analysis expects: modal coordinates first)."""
    def system_at(U):
        w = np.asarray(omega_of_U(U), dtype=float)
        z = np.asarray(zeta_of_U(U), dtype=float)
        n = len(w)
        K, C = np.diag(w**2), np.diag(2 * z * w)
        if coupling is not None:
            K = K + coupling(U)
        return np.block([[np.zeros((n, n)), np.eye(n)], [-K, -C]])
    return system_at


def test_a_system_unstable_at_the_first_airspeed_is_reported_unstable():
    system = oscillators(lambda U: [10.0, 30.0], lambda U: [-0.05, 0.02])  # mode 1 negatively damped throughout
    result = stability_analysis(system, np.arange(10.0, 50.0, 1.0), np.array([10.0, 30.0]))
    assert result.flutter_status == "at_or_below_first_airspeed"
    assert result.flutter_speed == 10.0 and result.flutter_mode == 0
    assert result.metrics()["flutter_status"] == "at_or_below_first_airspeed"


def test_a_real_root_positive_from_the_first_airspeed_is_divergence_at_or_below_it():
    def system(U):
        return np.array([[0.0, 1.0], [4.0 + 0.1 * U, -1.0]])  # x'' + x' - (4 + 0.1 U) x = 0: a real root > 0
    result = stability_analysis(system, np.arange(5.0, 20.0, 1.0), np.array([0.0]))
    assert result.divergence_status == "at_or_below_first_airspeed" and result.divergence_speed == 5.0


def test_neutral_roots_within_the_damping_tolerance_are_not_flutter():
    # real parts of +-1e-13 alternating from one airspeed to the next: an undamped, uncoupled mode
    def system(U):
        A = oscillators(lambda U: [12.0, 40.0], lambda U: [0.0, 0.03])(U)
        return A + (1e-13 if int(U) % 2 else -1e-13) * np.eye(4)
    result = stability_analysis(system, np.arange(10.0, 40.0, 1.0), np.array([12.0, 40.0]))
    assert result.flutter_status == "none_in_range" and result.flutter_speed is None


def test_flutter_onset_is_interpolated_where_the_damping_ratio_crosses_zero():
    system = oscillators(lambda U: [10.0, 25.0], lambda U: [0.04 - 0.002 * U, 0.03])  # zeta_1 = 0 at U = 20
    result = stability_analysis(system, np.arange(5.5, 40.0, 1.0), np.array([10.0, 25.0]))
    assert result.flutter_status == "found"
    assert result.flutter_speed == pytest.approx(20.0, abs=0.05)
    assert result.flutter_frequency_hz * 2 * np.pi == pytest.approx(10.0 * np.sqrt(1 - 0.0**2), rel=1e-3)
    assert result.flutter_mode == 0


def test_flutter_onset_is_interpolated_on_the_crossing_root_beside_an_undamped_in_table_mode():
    """Issue 23: an undamped mode (zeta = 0 at every airspeed, inside the table) held the all-root measure at 0,
    so the onset snapped to the grid point below the crossing (19.5 here, 30.0 for the HALE wing)."""
    system = oscillators(lambda U: [6.0, 10.0, 25.0], lambda U: [0.0, 0.04 - 0.002 * U, 0.03])   # crossing: 20
    result = stability_analysis(system, np.arange(5.5, 40.0, 1.0), np.array([6.0, 10.0, 25.0]),
                                semi_chord=0.15, k_max=2.0)
    assert result.flutter_status == "found" and result.flutter_mode == 1
    assert result.flutter_speed == pytest.approx(20.0, abs=0.02)
    assert result.flutter_frequency_hz * 2 * np.pi == pytest.approx(10.0, rel=1e-3)


def test_tracking_by_eigenvector_keeps_mode_identity_where_two_frequencies_cross():
    """Mode 1 (10 rad/s at U = 0, rising) and mode 2 (14 rad/s, falling) cross at U = 10 with equal damping
    there; mode 1 then goes unstable at U = 20. Nearest-neighbour matching swaps the branches at the crossing
    and names mode 2."""
    system = oscillators(lambda U: [10.0 + 0.2 * U, 14.0 - 0.2 * U],
                         lambda U: [0.02 - 0.002 * (U - 10.0), 0.02 + 0.002 * (U - 10.0)])
    airspeeds = np.arange(0.5, 30.0, 1.0)
    result = stability_analysis(system, airspeeds, np.array([10.0, 14.0]))
    np.testing.assert_allclose(np.abs(result.roots[:, 0]), 10.0 + 0.2 * airspeeds, rtol=1e-9)
    np.testing.assert_allclose(np.abs(result.roots[:, 1]), 14.0 - 0.2 * airspeeds, rtol=1e-9)
    assert result.flutter_status == "found" and result.flutter_mode == 0
    assert result.flutter_speed == pytest.approx(20.0, abs=0.05)


def test_roots_outside_the_aerodynamic_table_are_flagged_and_their_instability_is_not_called_flutter():
    # semi-chord 0.5 m, table up to k = 0.5: mode 2 at 60 rad/s leaves the table below U = 60 m/s and is
    # unstable there only (zeta < 0 for U < 40)
    system = oscillators(lambda U: [10.0, 60.0], lambda U: [0.03, -0.01 if U < 40 else 0.02])
    result = stability_analysis(system, np.arange(20.0, 80.0, 2.0), np.array([10.0, 60.0]), semi_chord=0.5,
                                k_max=0.5)
    assert result.flutter_speed is None and result.flutter_status == "only_outside_aero_table"
    assert result.unstable_outside_table[0]["mode"] == 2
    assert result.unstable_outside_table[0]["airspeed_ms"] == 20.0
    assert result.modes_outside_table() == {"mode02": [20.0, 58.0]}
    assert "mode02 20-58 m/s" in result.summary()


def test_stable_in_the_range_is_told_from_not_analysed():
    system = oscillators(lambda U: [10.0, 20.0], lambda U: [0.02, 0.02])
    stable = stability_analysis(system, np.arange(10.0, 30.0, 1.0), np.array([10.0, 20.0]), semi_chord=0.5,
                                k_max=2.0)
    assert stable.flutter_status == "none_in_range" and stable.modes_outside_table() == {}
    unknown = stability_analysis(system, np.arange(10.0, 30.0, 1.0), np.array([10.0, 20.0]), semi_chord=0.5,
                                 k_max=0.01)
    assert unknown.flutter_status == "not_analysed"
    assert unknown.metrics()["flutter_speed_ms"] is None


# ---- the whole chain ----------------------------------------------------------------------------------------
HALE = dict(span=16.0, chord=1.0, EI=2.0e4, EI_in=4.0e6, GJ=1.0e4, EA=1.0e9, m=0.75, I_ea=0.1, elastic_axis=0.5,
            cg=0.5, n_elements=16, n_modes=6, spanwise_panels=16, chordwise_panels=4,
            kred=(0.0, 0.025, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.8, 1.2))
HALE_RHO = 0.0889   # 20 km altitude (Patil, Hodges & Cesnik 2001)


@pytest.fixture(scope="module")
def hale():
    """The HALE-like wing of Patil, Hodges & Cesnik (2001), undamped: 16 m semi-span, 1 m chord; its in-plane
    (chordwise) bending mode at ~31.7 rad/s sits next to the torsion mode at ~31.1 rad/s and is not coupled to
    the aerodynamics at all (roots with real parts of order 1e-14)."""
    cfg = uniform_wing_config(**HALE)
    cfg["structure"]["modal_damping"] = 0.0
    raw = RawMatrices(raw_matrices(wing_from_config(cfg), 0.0), {}, "hale")
    gaf = generalised_aero_forces(raw, 4)
    k = raw["kred"]
    fit = fit_aerodynamics(gaf, default_lag_poles(k, 4), default_lag_poles(k, 4))
    return raw, fit


def _dominant_dof(raw, mode):
    phi = raw["PHIgf"].reshape(-1, 6, raw.n_modes)[:, :, mode]
    return int(np.argmax(np.abs(phi).max(axis=0)))  # 0 ux (in-plane), 2 uz (bending), 4 ry (torsion)


def test_hale_wing_flutters_in_torsion_not_on_its_neutral_in_plane_mode(hale):
    raw, fit = hale
    omega, _ = wind_off_modes(raw["Mff"], raw["Kff"])
    torsion = [m for m in range(raw.n_modes) if _dominant_dof(raw, m) == 4][0]
    in_plane = [m for m in range(raw.n_modes) if _dominant_dof(raw, m) == 0][0]
    assert abs(omega[torsion] - omega[in_plane]) < 1.0  # the close pair that swaps under nearest-neighbour tracking

    def system(U):  # the neutral in-plane root at +-1e-12 alternately, as round-off leaves it
        return aeroelastic_system_matrix(raw, fit, U, HALE_RHO) + (1e-12 if int(2 * U) % 2 else -1e-12) * \
            np.eye(2 * raw.n_modes + 4 * raw.n_modes)

    result = stability_analysis(system, np.arange(10.0, 40.01, 0.5), omega, semi_chord=0.5,
                                k_max=float(raw["kred"].max()), wind_off_shapes=wind_off_modes(raw["Mff"], raw["Kff"])[1])
    assert result.flutter_status == "found"
    assert result.flutter_mode == torsion
    # coarse panels: 26.5 m/s here (30.5 m/s with 32 x 8 panels and 6 lags; strip theory 32.2 m/s) -- and not
    # the 10-20 m/s of the neutral in-plane mode
    assert 25.0 < result.flutter_speed < 33.0
    assert np.nanmax(np.abs(result.damping[:, in_plane])) < 1e-9


def test_a_model_without_stiffness_is_reported_unstable_at_the_first_airspeed(coarse_raw, coarse_fit):
    """Finding 3: an all-zero Kff gave eigenvalues of +66 1/s and metrics 'flutter None, divergence None'."""
    m = dict(coarse_raw.m)
    m["Kff"] = np.zeros_like(m["Kff"])
    raw = RawMatrices(m, coarse_raw.meta, "zero Kff")
    result = analyse_stability(raw, coarse_fit[1], 1.2, {"airspeed_min_ms": 10.0, "airspeed_max_ms": 80.0,
                                                         "airspeed_step_ms": 5.0})
    assert "at_or_below_first_airspeed" in (result.flutter_status, result.divergence_status)
    assert result.divergence_speed == 10.0 or result.flutter_speed == 10.0


def test_the_coarse_demonstrator_is_stable_up_to_80_ms_with_a_clear_verdict(coarse_raw, coarse_fit):
    result = analyse_stability(coarse_raw, coarse_fit[1], 1.2, {"airspeed_min_ms": 10.0, "airspeed_max_ms": 80.0,
                                                                "airspeed_step_ms": 2.0})
    metrics = result.metrics()
    assert metrics["flutter_status"] == "none_in_range" and metrics["divergence_status"] == "none_in_range"
    assert metrics["flutter_speed_ms"] is None and metrics["stability_range_ms"] == [10.0, 80.0]
    # the high modes leave the k table at low airspeed: said, not hidden
    assert metrics["stability_modes_outside_aero_table"]
