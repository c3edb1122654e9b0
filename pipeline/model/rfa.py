"""Rational function approximation of tabulated unsteady aerodynamics (Roger, paper Eq. 6).

With the non-dimensional Laplace variable ``p = s c_ref / (2U)`` (= i k on the imaginary axis),

    Q(p) ~ A0 + p A1 + p^2 A2 + sum_l A_{l+2} p / (p + beta_l)

is fitted to ``Q(i k)`` at the tabulated reduced frequencies by linear least squares: all coefficient matrices
are real and every element shares the same basis, so one ``lstsq`` solves every element at once. The steady
value is weighted heavily so the quasi-static aerodynamics (divergence, static loads) are kept.

The gust column needs more: its panels are reached by the gust one after the other (penetration delay
``x_j / U``), a phase that grows linearly with k and that lag terms alone cannot follow. The panels are split
into groups along x; group g is delayed by its own strictly proper Pade approximant ``P_g(p)`` of
``exp(-p T_g)`` (order chosen for the tabulated k range), and what remains of its column (the small spread of
delays inside the group and the unsteady build-up of lift) is smooth and fitted by Roger terms:

    Q_G(p) ~ sum_g P_g(p) [G0_g + p G1_g + sum_l G_lg p / (p + gamma_l)].

Two alternatives were tried and rejected: a free least-squares fit over the taps of one delay chain is
ill-conditioned (the taps are nearly collinear at low k, the coefficients come out huge and cancelling, and any
discretisation error is amplified); a chain of many first-order sections has poles close to the Nyquist
frequency of the 1 ms controller, so the discrete model departs from the continuous one. The Pade states and
group lags are the gust states (paper Eqs. 8-9); the model needs only the gust angle itself as input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RogerRFA:
    """Fitted Roger approximation. ``coefficients`` has shape (n_terms, n_rows, n_cols) in the order
    ``A0, [A1], [A2], A_lag_1 .. A_lag_n``; ``poles`` are the lag roots beta_l (reduced, > 0)."""

    poles: np.ndarray
    coefficients: np.ndarray
    has_velocity_term: bool
    has_acceleration_term: bool

    def term(self, name: str) -> np.ndarray:
        """One coefficient matrix: ``'A0'``, ``'A1'``, ``'A2'`` (zeros if not fitted)."""
        index = {"A0": 0}
        i = 1
        if self.has_velocity_term:
            index["A1"] = i
            i += 1
        if self.has_acceleration_term:
            index["A2"] = i
        if name not in index:
            return np.zeros(self.coefficients.shape[1:])
        return self.coefficients[index[name]]

    @property
    def lag_terms(self) -> np.ndarray:
        """(n_lags, n_rows, n_cols)."""
        return self.coefficients[-len(self.poles):] if len(self.poles) else self.coefficients[:0]

    def evaluate(self, k: np.ndarray) -> np.ndarray:
        """Q(i k) of the approximation, shape (n_k, n_rows, n_cols)."""
        basis = roger_basis(np.asarray(k, dtype=float), self.poles, self.has_velocity_term,
                            self.has_acceleration_term)
        return np.einsum("kt,trc->krc", basis, self.coefficients)


def roger_basis(k: np.ndarray, poles: np.ndarray, velocity: bool = True, acceleration: bool = True) -> np.ndarray:
    """Basis functions of Roger's form at p = i k, shape (n_k, n_terms)."""
    p = 1j * np.asarray(k, dtype=float)
    columns = [np.ones_like(p)]
    if velocity:
        columns.append(p)
    if acceleration:
        columns.append(p**2)
    columns += [p / (p + beta) for beta in poles]
    return np.column_stack(columns)


def _weighted_real_lstsq(basis: np.ndarray, Q: np.ndarray, k: np.ndarray, steady_weight: float) -> np.ndarray:
    """Solve basis @ X ~ Q for real X, stacking real and imaginary parts; returns (n_terms, n_rows, n_cols)."""
    n_k, n_terms = basis.shape
    rows, cols = Q.shape[1:]
    weights = np.where(k == 0.0, steady_weight, 1.0)
    lhs = np.vstack([weights[:, None] * basis.real, weights[:, None] * basis.imag])
    rhs_c = weights[:, None] * Q.reshape(n_k, -1)
    rhs = np.vstack([rhs_c.real, rhs_c.imag])
    X, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return X.reshape(n_terms, rows, cols)


def fit_roger_rfa(k: np.ndarray, Q: np.ndarray, poles: np.ndarray, velocity: bool = True,
                  acceleration: bool = True, steady_weight: float = 100.0) -> RogerRFA:
    """Least-squares Roger fit of ``Q`` (n_k, n_rows, n_cols) tabulated at reduced frequencies ``k``."""
    k = np.asarray(k, dtype=float)
    poles = np.asarray(poles, dtype=float)
    basis = roger_basis(k, poles, velocity, acceleration)
    if basis.shape[1] > 2 * len(k) - 1:
        raise ValueError(f"RFA has {basis.shape[1]} terms but only {len(k)} reduced frequencies")
    coefficients = _weighted_real_lstsq(basis, Q, k, steady_weight)
    return RogerRFA(poles, coefficients, velocity, acceleration)


@dataclass(frozen=True)
class GustRFA:
    """Gust approximation: panel groups, each delayed by its own Pade approximant and fitted by Roger terms.

    ``Q_G(p) ~ sum_g P_g(p) [G0_g + p G1_g + sum_l G_lg p / (p + gamma_l)]`` where ``P_g`` is the strictly proper
    (n_g - 1, n_g) Pade approximant of the delay ``exp(-p T_g)`` of group g. Being strictly proper, each delayed
    gust signal has a rate without differentiating the input, which the ``G1`` term (non-circulatory lift of a
    convected downwash) needs. ``groups`` is a Roger fit whose columns are the panel groups.
    """

    group_delays: np.ndarray  # (n_groups,) T_g in semi-chords (reduced time)
    group_orders: np.ndarray  # (n_groups,) Pade orders n_g
    groups: RogerRFA          # coefficients (2 + n_lags, n_rows, n_groups)

    def delay_responses(self, k: np.ndarray) -> np.ndarray:
        """P_g(i k) of every group, (n_k, n_groups)."""
        return np.column_stack([pade_delay_response(k, T, n) for T, n in zip(self.group_delays, self.group_orders)])

    def evaluate(self, k: np.ndarray) -> np.ndarray:
        """Q_G(i k), shape (n_k, n_rows)."""
        k = np.asarray(k, dtype=float)
        return np.einsum("krg,kg->kr", self.groups.evaluate(k), self.delay_responses(k))


def pade_delay_coefficients(delay: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (ascending powers of p) of the (order-1, order) Pade approximant of
    ``exp(-p delay)``; strictly proper, unit gain at p = 0.

    Kept beside ``control.pade(delay, order, numdeg=order - 1)``, the same approximant (coefficients within
    1e-15 relative, test), because that one rounds differently: the committed ASE models -- and through their
    hashes the trained policies -- would change in their last bits.
    """
    from math import factorial

    n, m = int(order), int(order) - 1
    num = np.array([factorial(m + n - j) * factorial(m) / (factorial(m + n) * factorial(j) * factorial(m - j))
                    * (-delay) ** j for j in range(m + 1)])
    den = np.array([factorial(m + n - j) * factorial(n) / (factorial(m + n) * factorial(j) * factorial(n - j))
                    * delay**j for j in range(n + 1)])
    return num, den


def pade_delay_response(k: np.ndarray, delay: float, order: int) -> np.ndarray:
    """(order-1, order) Pade approximant of exp(-i k delay), shape (n_k,) (``polyval`` of the coefficients, what
    :func:`scipy.signal.freqs` would do)."""
    p = 1j * np.asarray(k, dtype=float)
    num, den = pade_delay_coefficients(delay, order)
    return np.polyval(num[::-1], p) / np.polyval(den[::-1], p)


def pade_order_for(delay: float, k_max: float, tolerance: float, max_order: int = 12) -> int:
    """Smallest Pade order whose delay error stays below ``tolerance`` for all k <= k_max."""
    k = np.linspace(0.0, k_max, 200)
    exact = np.exp(-1j * k * delay)
    for order in range(1, max_order + 1):
        if np.max(np.abs(pade_delay_response(k, delay, order) - exact)) <= tolerance:
            return order
    return max_order


def fit_gust_rfa(k: np.ndarray, Q_groups: np.ndarray, group_delays: np.ndarray, lag_poles: np.ndarray,
                 delay_tolerance: float = 0.01) -> GustRFA:
    """Fit the gust columns of the panel groups, ``Q_groups`` (n_k, n_rows, n_groups) including their delays.

    Each group's column is divided by its Pade delay, which leaves a smooth function of k (the spread of delays
    inside the group and the unsteady lift build-up) for the Roger terms.
    """
    k = np.asarray(k, dtype=float)
    orders = np.array([pade_order_for(T, float(k.max()), delay_tolerance) for T in group_delays], dtype=int)
    delays = np.column_stack([pade_delay_response(k, T, n) for T, n in zip(group_delays, orders)])
    groups = fit_roger_rfa(k, Q_groups / delays[:, None, :], lag_poles, velocity=True, acceleration=False)
    return GustRFA(np.asarray(group_delays, dtype=float), orders, groups)


def relative_error_per_column(Q: np.ndarray, Q_fit: np.ndarray) -> np.ndarray:
    """Largest error over k relative to the column's largest magnitude over k, shape (n_cols,).

    For a column c: ``max_k ||Q_fit[k, :, c] - Q[k, :, c]|| / max_k ||Q[k, :, c]||`` (2-norm over rows).
    """
    err = np.linalg.norm(Q_fit - Q, axis=1).max(axis=0)
    ref = np.linalg.norm(Q, axis=1).max(axis=0)
    return err / np.where(ref > 0, ref, 1.0)


def relative_error_per_k(Q: np.ndarray, Q_fit: np.ndarray) -> np.ndarray:
    """Error at each reduced frequency relative to the largest magnitude of the table, shape (n_k,)."""
    return np.linalg.norm((Q_fit - Q).reshape(len(Q), -1), axis=1) / np.linalg.norm(Q.reshape(len(Q), -1), axis=1).max()


def default_lag_poles(k: np.ndarray, n_lags: int) -> np.ndarray:
    """Lag roots spread geometrically over the tabulated range (a common, robust choice)."""
    k_max = float(np.max(k))
    return np.geomspace(0.05 * k_max, 1.2 * k_max, n_lags) if n_lags else np.zeros(0)
