"""The one frequency-response evaluation (pipeline.io.ase_model.transfer_matrix) against closed forms: a
defective A (Jordan chain, the shape of the gust penetration-delay states) through the Schur path, a
diagonalisable one through the eigen path, and a real ASE model against a solve per point."""

import numpy as np
import pytest

from pipeline.io.ase_model import transfer_matrix


def _unit_circle(n=64):
    return np.exp(1j * np.linspace(0.01, np.pi, n))


def test_jordan_chain_response_is_the_repeated_pole():
    """C (zI - J)^-1 B of an n x n Jordan block J = lam I + N from the last state to the first is
    (z - lam)^-n: a defective A whose eigenvectors are singular (the eigen path cannot serve it)."""
    n, lam = 6, 0.5
    A = lam * np.eye(n) + np.eye(n, k=1)
    B = np.zeros((n, 1)); B[-1, 0] = 1.0
    C = np.zeros((1, n)); C[0, 0] = 1.0
    z = _unit_circle()
    G = transfer_matrix(A, B, C, np.zeros((1, 1)), z)
    np.testing.assert_allclose(G[:, 0, 0], (z - lam) ** -n, rtol=1e-10)


def test_diagonalisable_response_matches_a_solve_per_point():
    rng = np.random.default_rng(0)
    n = 12
    A = rng.standard_normal((n, n)) * 0.2
    B, C, D = rng.standard_normal((n, 2)), rng.standard_normal((3, n)), rng.standard_normal((3, 2))
    z = _unit_circle()
    expected = np.array([C @ np.linalg.solve(p * np.eye(n) - A, B) + D for p in z])
    np.testing.assert_allclose(transfer_matrix(A, B, C, D, z), expected, rtol=1e-9, atol=1e-12)


def test_defective_block_coupled_to_a_modal_part():
    """A modal part driven by a delay chain (block upper-triangular, as an ASE model's gust states): the Schur
    path equals a solve per point to round-off."""
    rng = np.random.default_rng(1)
    n_modal, n_chain = 10, 8
    A = np.zeros((n_modal + n_chain,) * 2)
    A[:n_modal, :n_modal] = rng.standard_normal((n_modal, n_modal)) * 0.25
    A[n_modal:, n_modal:] = np.eye(n_chain, k=-1)            # shift register: z^-k delays, all poles at 0
    A[:n_modal, n_modal:] = rng.standard_normal((n_modal, n_chain))
    B = np.zeros((n_modal + n_chain, 2)); B[n_modal, 0] = 1.0; B[:n_modal, 1] = rng.standard_normal(n_modal)
    C, D = rng.standard_normal((4, n_modal + n_chain)), np.zeros((4, 2))
    z = _unit_circle()
    eye = np.eye(A.shape[0])
    expected = np.array([C @ np.linalg.solve(p * eye - A, B) + D for p in z])
    assert np.linalg.cond(np.linalg.eig(A)[1]) > 1e8       # the Schur path is the one exercised
    np.testing.assert_allclose(transfer_matrix(A, B, C, D, z), expected, rtol=1e-9, atol=1e-12)


def test_empty_state_is_the_feedthrough():
    D = np.array([[2.0, -1.0]])
    G = transfer_matrix(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), D, _unit_circle(5))
    assert G.shape == (5, 1, 2) and np.all(G == D)
