"""Doublet Lattice aerodynamic influence coefficients of a half wing at a wind-tunnel wall, via panelaero.

``Qjj(k)`` maps the normalised downwash at the panels' control points (an angle of attack, positive for
upwash) to the pressure-coefficient jump Delta c_p (positive = lift along the panel normal). The wall is a
reflection plane: we compute the mirrored full-span grid and fold the result onto the half wing,
``Q_half = Q_RR + Q_RL P`` (symmetric motion: the mirror panel sees the same downwash). panelaero's own half-model
option is not used because it gives wrong unsteady results (k_red = 0.1: CL 5.02+0.17j against 4.77-0.41j for
the full wing; docs/model.md, "Aerodynamics").

Facts about panelaero this module relies on: ``DLM.calc_Qjj(aerogrid, Ma, k)`` takes ``k = omega / U`` in 1/m
(so the reduced frequency is divided by the reference semi-chord), and importing it switches numpy's floating
point errors off for the whole process, which we undo.
"""

from __future__ import annotations

import numpy as np

from pipeline.model.aerogrid import PanelGrid, mirrored_full_span


def _import_panelaero():
    saved = np.geterr()
    try:
        from panelaero import DLM, VLM  # noqa: F401  (import side effect: np.seterr(all='ignore'))
    finally:
        np.seterr(**saved)
    return DLM, VLM


def full_span_Qjj(full_grid: PanelGrid, mach: float, k_per_m: float) -> np.ndarray:
    """Q of a full (already mirrored) grid at one ``k = omega/U`` [1/m], shape (n, n), complex.

    panelaero returns ``-inv(A)`` with ``A`` the downwash-from-pressure influence matrix; with its sign
    convention a positive normalwash means flow *into* the panel from below, i.e. upwash. The sign is fixed by
    the steady lift-curve-slope test in ``tests/model/test_aero.py``.
    """
    DLM, _ = _import_panelaero()
    saved = np.geterr()
    try:
        np.seterr(all="ignore")  # the kernel hits expected removable singularities
        Q = DLM.calc_Qjj(full_grid.to_panelaero(), mach, float(k_per_m))
    finally:
        np.seterr(**saved)
    return np.asarray(Q, dtype=complex)


def half_wing_Qjj(grid: PanelGrid, mach: float, reduced_frequencies: np.ndarray, reference_chord: float,
                  progress=None) -> np.ndarray:
    """Folded half-wing AICs at every reduced frequency ``k = omega c_ref / (2U)``, shape (n_k, n, n)."""
    full, mirror_of = mirrored_full_span(grid)
    n = grid.n
    out = np.empty((len(reduced_frequencies), n, n), dtype=complex)
    semi_chord = 0.5 * reference_chord
    for i, k in enumerate(reduced_frequencies):
        Q = full_span_Qjj(full, mach, k / semi_chord)
        right = n + np.arange(n)
        out[i] = Q[np.ix_(right, right)] + Q[np.ix_(right, mirror_of)]
        if progress is not None:
            progress(i + 1, len(reduced_frequencies))
    return out


def steady_lift_slope(grid: PanelGrid, Qjj_steady: np.ndarray, reference_area: float) -> float:
    """dC_L/d(alpha) of the grid [1/rad] from its steady AIC (uniform unit angle of attack)."""
    dcp = np.real(Qjj_steady) @ np.ones(grid.n)
    lift = np.sum(dcp * grid.areas() * grid.normals()[:, 2])
    return float(lift / reference_area)
