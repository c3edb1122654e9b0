"""Doublet Lattice wrapper against an independent vortex-lattice solution and the mirror/fold identity."""

import dataclasses

import numpy as np
import pytest

from pipeline.model.aerogrid import half_wing_grid, mirrored_full_span
from pipeline.model.dlm import full_span_Qjj, half_wing_Qjj, steady_lift_slope

from .wings import uniform_wing


def _segment_velocity(P, A, B):
    """Velocity at points P (n, 3) induced by unit-strength straight vortex segments A -> B (m, 3): (n, m, 3)."""
    r1 = P[:, None, :] - A[None]
    r2 = P[:, None, :] - B[None]
    r0 = (B - A)[None]
    cross = np.cross(r1, r2)
    cross2 = np.sum(cross**2, axis=-1)
    n1 = np.linalg.norm(r1, axis=-1)
    n2 = np.linalg.norm(r2, axis=-1)
    dot = np.sum(r0 * (r1 / n1[..., None] - r2 / n2[..., None]), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = cross / (4 * np.pi * cross2[..., None]) * dot[..., None]
    return np.nan_to_num(v)


def horseshoe_vlm_lift_slope(grid, reference_area):
    """Classic horseshoe vortex lattice (Katz & Plotkin ch. 12): bound vortex on the quarter chord, trailing
    legs to x = +infinity, flow tangency at the three-quarter-chord points. Independent of panelaero."""
    A, B = grid.quarter_chord_points()
    far = np.array([1.0e5, 0.0, 0.0])
    cp = grid.control_points()
    w = (_segment_velocity(cp, A + far, A) + _segment_velocity(cp, A, B) + _segment_velocity(cp, B, B + far))[..., 2]
    gamma = np.linalg.solve(w, -np.ones(len(cp)))  # unit freestream at unit angle of attack
    span_widths = B[:, 1] - A[:, 1]
    return 2.0 * np.sum(gamma * span_widths) / reference_area


@pytest.fixture(scope="module")
def rectangular():
    """The project's check case (docs/model.md): a 1.6 m x 0.3 m rectangular semi-span, 20 x 8 panels."""
    wing = uniform_wing(span=1.6, chord=0.3, spanwise_panels=20, chordwise_panels=8)
    grid = half_wing_grid(wing)
    return wing, grid


def test_steady_lift_slope_matches_an_independent_vortex_lattice(rectangular):
    wing, grid = rectangular
    Q = half_wing_Qjj(grid, 0.0, np.array([0.0]), wing.reference_chord)[0]
    cla = steady_lift_slope(grid, Q, 1.6 * 0.3)
    full, _ = mirrored_full_span(grid)
    cla_vlm = horseshoe_vlm_lift_slope(full, 2 * 1.6 * 0.3)
    assert cla == pytest.approx(4.98, abs=0.02)  # the value measured when the DLM chain was built
    assert cla == pytest.approx(cla_vlm, rel=0.03)
    # aspect ratio 10.7: Helmbold's lifting-line estimate 5.22/rad, a few per cent above a vortex lattice
    assert 4.7 < cla < 5.3


def test_folded_half_model_equals_the_full_span_model(rectangular):
    wing, grid = rectangular
    k = np.array([0.0, 0.1, 0.5])
    Q_half = half_wing_Qjj(grid, 0.0, k, wing.reference_chord)
    full, _ = mirrored_full_span(grid)
    for i, kk in enumerate(k):
        Q_full = full_span_Qjj(full, 0.0, kk / (0.5 * wing.reference_chord))
        lift_half = np.sum((Q_half[i] @ np.ones(grid.n)) * grid.areas())
        lift_full = np.sum((Q_full @ np.ones(full.n)) * full.areas())
        assert lift_half == pytest.approx(0.5 * lift_full, rel=0.005)


def test_mirrored_panels_keep_upward_normals_and_left_to_right_corners(rectangular):
    _, grid = rectangular
    full, mirror_of = mirrored_full_span(grid)
    assert np.all(full.normals()[:, 2] > 0.999)
    c = full.corners
    assert np.all(c[:, 3, 1] > c[:, 0, 1])  # front-right has larger y than front-left
    assert np.allclose(full.control_points()[mirror_of] * [1, -1, 1], grid.control_points())


def test_unsteady_lift_lags_and_drops_with_reduced_frequency(rectangular):
    """Heaving-free oscillating angle of attack: |C_L| falls and its phase lags as k grows (Theodorsen trend)."""
    wing, grid = rectangular
    Q = half_wing_Qjj(grid, 0.0, np.array([0.0, 0.1, 0.3]), wing.reference_chord)
    cl = [np.sum((q @ np.ones(grid.n)) * grid.areas()) / (1.6 * 0.3) for q in Q]
    assert abs(cl[1]) < abs(cl[0]) and np.angle(cl[1]) < 0


def test_panelaero_import_does_not_change_numpy_error_state():
    before = np.geterr()
    from pipeline.model.dlm import _import_panelaero

    _import_panelaero()
    assert np.geterr() == before
