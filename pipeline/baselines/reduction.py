"""Balanced truncation of a stable continuous state-space model (square-root method).

The Gramians ``Wc`` (``A Wc + Wc A^T + B B^T = 0``) and ``Wo`` (``A^T Wo + Wo A + C^T C = 0``) are factored
as ``Wc = S S^T`` and ``Wo = R R^T``; the SVD ``R^T S = U Sigma V^T`` gives the Hankel singular values
``Sigma`` and the projections ``T_left = Sigma_r^{-1/2} U_r^T R^T``, ``T_right = S V_r Sigma_r^{-1/2}``.
The reduced model ``(T_left A T_right, T_left B, C T_right, D)`` keeps the ``order`` most controllable and
observable directions and satisfies the a-priori bound ``||G - G_r||_inf <= 2 sum(Sigma[order:])``.

``method="residualise"`` (singular perturbation approximation) keeps the same balanced coordinates but sets
the derivatives of the discarded states to zero instead of the states themselves: ``A_r = A11 - A12 A22^-1
A21`` etc. It has the same error bound and matches the steady-state (DC) gain exactly, which matters here:
a truncated model of a clamped wing has a small spurious steady acceleration, and the reward's integrated
acceleration (a 0.05 Hz leaky integrator) amplifies it a hundredfold.
(python-control's ``balred`` needs slycot, which this project does not ship; this is the same algorithm.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov


@dataclass(frozen=True)
class ReducedModel:
    """Balanced-truncated model ``(A, B, C, D)`` and the Hankel singular values of the full model."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    hankel_singular_values: np.ndarray

    @property
    def error_bound(self) -> float:
        """``2 * sum`` of the discarded Hankel singular values (bound on the H-infinity error)."""
        return 2.0 * float(np.sum(self.hankel_singular_values[self.A.shape[0]:]))


def _gramian_factor(W: np.ndarray) -> np.ndarray:
    """A factor ``F`` with ``W = F F^T`` for a symmetric positive semi-definite ``W`` (eigen-based, robust)."""
    W = 0.5 * (W + W.T)
    lam, V = np.linalg.eigh(W)
    return V * np.sqrt(np.clip(lam, 0.0, None))[None, :]


def balanced_truncation(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, order: int,
                        method: str = "truncate") -> ReducedModel:
    """Reduce a stable continuous model to ``order`` states by balanced truncation or residualisation.

    ``method``: ``"truncate"`` (exact at infinite frequency, keeps ``D``) or ``"residualise"`` (exact at
    DC, changes ``D``). Directions with Hankel singular values below ``1e-14 * sigma_max`` are truncated in
    both cases (they are numerically unobservable or unreachable).
    """
    if method not in ("truncate", "residualise"):
        raise ValueError(f"method must be 'truncate' or 'residualise', not {method!r}")
    if np.max(np.linalg.eigvals(A).real) >= 0:
        raise ValueError("balanced truncation needs a stable (Hurwitz) A")
    Wc = solve_continuous_lyapunov(A, -B @ B.T)
    Wo = solve_continuous_lyapunov(A.T, -C.T @ C)
    S, R = _gramian_factor(Wc), _gramian_factor(Wo)
    U, sigma, Vt = np.linalg.svd(R.T @ S)
    n_minimal = int(np.sum(sigma > sigma[0] * 1e-14))
    order = int(min(order, n_minimal))
    kept = order if method == "truncate" else n_minimal
    inv_sqrt = 1.0 / np.sqrt(sigma[:kept])
    T_left = inv_sqrt[:, None] * (U[:, :kept].T @ R.T)
    T_right = (S @ Vt[:kept].T) * inv_sqrt[None, :]
    Ab, Bb, Cb = T_left @ A @ T_right, T_left @ B, C @ T_right
    if method == "truncate" or order == kept:
        return ReducedModel(A=Ab, B=Bb, C=Cb, D=D.copy(), hankel_singular_values=sigma)
    r = slice(0, order)
    d = slice(order, kept)
    # x_d' = 0: x_d = -A22^-1 (A21 x_r + B2 u), substituted into the kept states' and the outputs' equations
    solve_A = np.linalg.solve(Ab[d, d], np.hstack([Ab[d, r], Bb[d]]))
    A21_, B2_ = solve_A[:, :order], solve_A[:, order:]
    return ReducedModel(A=Ab[r, r] - Ab[r, d] @ A21_, B=Bb[r] - Ab[r, d] @ B2_, C=Cb[:, r] - Cb[:, d] @ A21_,
                        D=D - Cb[:, d] @ B2_, hankel_singular_values=sigma)
