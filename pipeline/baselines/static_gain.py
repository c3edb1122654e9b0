"""Optimal static output feedback for the reward's H2 objective (output-feedback LQ, gradient-based).

For ``u = K y`` on a :class:`~pipeline.baselines.objective.DesignPlant` the closed loop is
``A_K = A + Bu K Cy``, ``C_K = Cz + Dzu K Cy`` and the objective is the squared H2 norm from the gust noise to
``z``::

    J(K) = trace(C_K P C_K^T),        P = A_K P A_K^T + Bw Bw^T        (controllability Gramian)
    dJ/dK = 2 (Bu^T L A_K + Dzu^T C_K) P Cy^T,   L = A_K^T L A_K + C_K^T C_K   (observability Gramian)

(Levine-Athans). ``J`` is finite only for stabilising ``K``; the optimiser starts from ``K = 0`` (the open
loop is stable) and every trial gain that destabilises any design model is rejected with an infinite cost, so
the line search backs off. Several models (airspeeds) can be optimised together by summing their costs
normalised by their open-loop values.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import minimize

from pipeline.baselines.objective import DesignPlant


def discrete_gramian(A: np.ndarray, Q: np.ndarray, max_doublings: int = 64) -> np.ndarray:
    """Solution ``X = sum_k A^k Q (A^T)^k`` of ``X = A X A^T + Q`` for a stable ``A`` (squared Smith iteration).

    ``X_{j+1} = X_j + A_j X_j A_j^T``, ``A_{j+1} = A_j^2`` sums 2^j terms per step. Chosen over the bilinear
    transform of ``scipy.linalg.solve_discrete_lyapunov``, which lost all accuracy on the observability
    Gramian of the augmented plant (poles within 3e-4 of the unit circle, repeated integrator poles).
    """
    X, Ak = Q.copy(), A.copy()
    for _ in range(max_doublings):
        X = X + Ak @ X @ Ak.T
        Ak = Ak @ Ak
        if np.max(np.abs(Ak)) < 1e-18:
            break
    return 0.5 * (X + X.T)


def h2_cost_and_gradient(plant: DesignPlant, K: np.ndarray) -> tuple[float, np.ndarray]:
    """``J(K)`` and ``dJ/dK`` (shape of ``K``: (n_u, n_y)); ``(inf, 0)`` if ``K`` is not stabilising."""
    A_K = plant.A + plant.Bu @ K @ plant.Cy
    if np.max(np.abs(np.linalg.eigvals(A_K))) >= 1.0 - 1e-9:
        return np.inf, np.zeros_like(K)
    C_K = plant.Cz + plant.Dzu @ K @ plant.Cy
    P = discrete_gramian(A_K, plant.Bw @ plant.Bw.T)
    L = discrete_gramian(A_K.T, C_K.T @ C_K)
    cost = float(np.trace(C_K @ P @ C_K.T))
    grad = 2.0 * (plant.Bu.T @ L @ A_K + plant.Dzu.T @ C_K) @ P @ plant.Cy.T
    return cost, grad


def observation_rms(plant: DesignPlant) -> np.ndarray:
    """Open-loop RMS of each observation under the design gust (used to scale the optimisation variables)."""
    P = discrete_gramian(plant.A, plant.Bw @ plant.Bw.T)
    return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", plant.Cy, P, plant.Cy), 1e-30))


@dataclass(frozen=True)
class StaticGainDesign:
    """Result of :func:`optimise_static_gain`. ``gain`` (n_u, n_y) [rad per observation unit]."""

    gain: np.ndarray
    cost: float
    open_loop_cost: float
    iterations: int
    converged: bool
    message: str
    wall_time_s: float
    iterations_backtracked: int = 0


def optimise_static_gain(plants: list[DesignPlant], command_scale: float, max_iter: int = 500,
                         gtol: float = 1e-6, first_step: float = 0.05,
                         accept: Callable[[np.ndarray], bool] | None = None) -> StaticGainDesign:
    """Minimise ``sum_i J_i(K) / J_i(0)`` over static gains ``K`` with BFGS.

    ``command_scale`` [rad] (the authority, e.g. 10 deg) and the observations' open-loop RMS on the first
    plant set the variable scaling ``K = command_scale * Kn / rms_y`` so that every normalised gain ``Kn`` is
    of order one (``first_step`` is the length of the first trial step in these units); observations that do not move in the open loop (the measured flap deflections) keep
    unit scaling (rad per rad). ``cost`` and ``open_loop_cost`` are reported for the first plant.

    ``accept(K)`` is a final check of a gain on plants the optimiser does not see (here: stability of the
    full-order models when ``plants`` are reduced ones). If the optimum fails it, the BFGS iterates are
    searched by bisection (the check is expensive) for a late one that passes, between the start (``K = 0``,
    which passes for an open-loop-stable plant) and the failing optimum; ``iterations_backtracked`` says
    how many iterates before the optimum the returned gain is.
    """
    start = time.perf_counter()
    ref = plants[0]
    n_u, n_y = ref.Bu.shape[1], ref.Cy.shape[0]
    rms = observation_rms(ref)
    # The measured flaps do not move in the open loop; on a reduced model they show a residue (~1e-8 of the
    # accelerations' RMS) that must not be mistaken for a signal, hence the generous threshold.
    moving = rms > 1e-6 * rms.max()
    scale = np.where(moving, command_scale / np.where(moving, rms, 1.0), 1.0)[None, :]  # (1, n_y)
    open_loop = [h2_cost_and_gradient(p, np.zeros((n_u, n_y)))[0] for p in plants]

    def normalised_cost(theta):
        K = theta.reshape(n_u, n_y) * scale
        total, grad = 0.0, np.zeros((n_u, n_y))
        for p, j0 in zip(plants, open_loop):
            j, g = h2_cost_and_gradient(p, K)
            if not np.isfinite(j):
                return np.inf, np.zeros(n_u * n_y)
            total += j / j0
            grad += g / j0
        return total, (grad * scale).ravel()

    # BFGS tries a unit step along -gradient first; scaling the cost so that this step is small keeps the
    # first trial gains inside the stabilising set (outside it the cost is infinite).
    grad0 = np.linalg.norm(normalised_cost(np.zeros(n_u * n_y))[1])
    cost_scale = first_step / max(grad0, 1e-300)

    def fun(theta):
        value, grad = normalised_cost(theta)
        return value * cost_scale, grad * cost_scale

    iterates = [np.zeros(n_u * n_y)]
    result = minimize(fun, iterates[0], jac=True, method="BFGS", callback=lambda x: iterates.append(x.copy()),
                      options={"maxiter": max_iter, "gtol": gtol * cost_scale})
    iterates.append(result.x)
    last = len(iterates) - 1
    chosen = last
    if accept is not None and not accept(iterates[last].reshape(n_u, n_y) * scale):
        passing, failing = 0, last
        while failing - passing > 1:
            middle = (passing + failing) // 2
            if accept(iterates[middle].reshape(n_u, n_y) * scale):
                passing = middle
            else:
                failing = middle
        chosen = passing
    K = iterates[chosen].reshape(n_u, n_y) * scale
    backtracked = last - chosen
    return StaticGainDesign(gain=K, cost=h2_cost_and_gradient(ref, K)[0], open_loop_cost=open_loop[0],
                            iterations=int(result.nit), converged=bool(result.success),
                            message=str(result.message), wall_time_s=time.perf_counter() - start,
                            iterations_backtracked=backtracked)
