"""The pipeline-wide memo of frequency responses (pipeline/io/response_cache.py) and the transfer matrix it
serves: the same bits with and without it, recomputed where an entry is unreadable, off on request."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.io import ase_model, response_cache
from pipeline.io.ase_model import transfer_matrix


def _defective_system(n: int = 120, seed: int = 0):
    """A stable discrete system with a delay chain (a nilpotent block: defective, so the Schur path)."""
    rng = np.random.default_rng(seed)
    A = np.zeros((n, n))
    A[: n // 2, : n // 2] = 0.9 * np.linalg.qr(rng.normal(size=(n // 2, n // 2)))[0]
    for k in range(n // 2, n - 1):
        A[k + 1, k] = 1.0                                   # shift register
    A[n // 2, 0] = 0.3
    B, C, D = rng.normal(size=(n, 2)), rng.normal(size=(3, n)), rng.normal(size=(3, 2))
    points = np.exp(2j * np.pi * np.geomspace(0.05, 500.0, 1200) * 1e-3)
    return A, B, C, D, points


def _reference(A, B, C, D, points):
    """The Schur-path computation as it was written before (scipy's solve_triangular per point)."""
    from scipy.linalg import schur, solve_triangular

    T, Z = schur(A, output="complex")
    CZ, ZhB = C @ Z, Z.conj().T @ B
    shifted, diagonal = -T, np.diag_indices(A.shape[0])
    out = np.empty((len(points),) + D.shape, dtype=complex)
    for i, p in enumerate(points):
        shifted[diagonal] = p - np.diag(T)
        out[i] = CZ @ solve_triangular(shifted, ZhB, check_finite=False) + D
    return out


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GLA_RESPONSE_CACHE_DIR", str(tmp_path / "responses"))
    monkeypatch.delenv("GLA_RESPONSE_CACHE", raising=False)
    return tmp_path / "responses"


def test_the_schur_path_gives_the_bits_of_scipys_triangular_solve(monkeypatch):
    monkeypatch.setenv("GLA_RESPONSE_CACHE", "off")
    system = _defective_system()
    assert np.linalg.cond(np.linalg.eig(system[0])[1]) > 1e8     # the Schur path is the one taken
    assert np.array_equal(transfer_matrix(*system), _reference(*system))


def test_a_memoised_response_is_the_same_array_and_is_not_computed_again(cache, monkeypatch):
    system = _defective_system()
    first = transfer_matrix(*system)
    assert len(list(cache.glob("*.npy"))) == 1
    calls = []
    monkeypatch.setattr(ase_model, "_transfer_matrix", lambda *a: calls.append(1) or _reference(*a))
    second = transfer_matrix(*system)
    assert calls == [] and np.array_equal(first, second) and second.flags.writeable
    other = list(system)
    other[1] = other[1] * 2.0                                    # other inputs: another entry
    transfer_matrix(*other)
    assert calls == [1] and len(list(cache.glob("*.npy"))) == 2


def test_an_unreadable_entry_is_recomputed_and_replaced(cache):
    system = _defective_system()
    first = transfer_matrix(*system)
    (entry,) = cache.glob("*.npy")
    entry.write_bytes(entry.read_bytes()[:100])                  # truncated (a crash mid-copy, a full disk)
    assert np.array_equal(transfer_matrix(*system), first)
    assert np.array_equal(np.load(entry), first)


def test_small_problems_and_an_opt_out_write_nothing(cache, monkeypatch):
    A, B, C, D, points = _defective_system(n=20)
    transfer_matrix(A, B, C, D, points)                          # 1200 x 20^2: below the memo's threshold
    assert not cache.exists()
    monkeypatch.setenv("GLA_RESPONSE_CACHE", "off")
    transfer_matrix(*_defective_system())
    assert not cache.exists()


def test_the_folder_is_kept_under_its_size_bound(cache, monkeypatch):
    monkeypatch.setattr(response_cache, "MAX_BYTES", 1)           # every new entry evicts the older ones
    transfer_matrix(*_defective_system(seed=0))
    transfer_matrix(*_defective_system(seed=1))
    assert len(list(cache.glob("*.npy"))) == 1
