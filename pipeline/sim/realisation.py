"""Diagonal (modal) realisation of a discrete linear plant, for fast batched simulation.

A discrete model ``x[k+1] = Ad x[k] + Bd u[k]``, ``y[k] = C x[k] + D u[k]`` with ``Ad = V diag(lam) V^-1`` is, in
modal coordinates ``zeta = V^-1 x``, a set of independent first-order recursions
``zeta_i[k+1] = lam_i zeta_i[k] + (V^-1 Bd)_i u[k]``. Two facts make this fast:

- a real plant's complex modes come in conjugate pairs whose contributions to ``y`` are conjugate, so only one
  mode of each pair is kept and its output weight doubled: ``y = Re(C_w zeta) + D u``;
- each mode is a one-pole filter, so the response to a *known* input history (the gust) is computed for the
  whole time series at once with :func:`scipy.signal.lfilter`, one call per mode, vectorised over runs.

Modes that the chosen inputs do not excite or the chosen outputs do not see are dropped (their contribution is
below round-off), which removes e.g. the gust states from the flap-to-sensor path.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.signal import lfilter

from pipeline.io.ase_model import ASEModel

MAX_RECONSTRUCTION_ERROR = 1e-9
"""Largest accepted relative error of ``V diag(lam) V^-1`` against ``Ad``; beyond it the plant is treated as
not safely diagonalisable (e.g. a defective delay chain) and the dense form is used instead."""

NEGLIGIBLE_MODE = 1e-13
"""A mode is dropped when its largest input-to-output gain bound is below this fraction of the largest one."""


@dataclass(frozen=True)
class ModalRealisation:
    """A discrete plant from ``inputs`` to ``outputs`` in diagonal form.

    Shapes: ``poles`` (n_m,) complex; ``B`` (n_m, n_u) complex; ``C`` (n_y, n_m) complex (conjugate-pair weight
    2 included); ``D`` (n_y, n_u) real. ``y = Re(C zeta) + D u``.
    """

    poles: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    @property
    def n_modes(self) -> int:
        return self.poles.shape[0]

    def initial_state(self, n_runs: int) -> np.ndarray:
        """Modal state at rest, (n_runs, n_m) complex."""
        return np.zeros((n_runs, self.n_modes), dtype=complex)

    def stepper(self):
        """``(advance, observe)`` for a per-sample loop: ``advance(z, u) -> z_next``, ``observe(z) -> C-part of y``.

        ``u`` is (n_runs, n_u); ``observe`` excludes the feed-through ``D u`` (the caller chooses which ``u``).
        """
        poles, Bt, Ct = self.poles, np.ascontiguousarray(self.B.T), np.ascontiguousarray(self.C.T)

        def advance(z, u):
            return poles * z + u @ Bt

        def observe(z):
            return (z @ Ct).real

        return advance, observe

    def response(self, u: np.ndarray) -> np.ndarray:
        """Output history for the input history ``u`` (n_runs, n_u, n_t), from rest: (n_runs, n_y, n_t)."""
        u = np.asarray(u, dtype=float)
        n_runs, _, n_t = u.shape
        y = np.einsum("yu,rut->ryt", self.D, u)
        for i in range(self.n_modes):
            # zeta_i[k] = sum_{j<k} lam^(k-1-j) b_i.u[j]: the one-pole filter 1/(z - lam).
            drive = np.einsum("u,rut->rt", self.B[i], u)
            zeta = lfilter([0.0, 1.0], [1.0, -self.poles[i]], drive, axis=-1)
            y += np.real(self.C[:, i, None, None] * zeta[None]).transpose(1, 0, 2)
        return y


@dataclass(frozen=True)
class DenseRealisation:
    """The same interface for a plant that is not safely diagonalisable: ``x[k+1] = A x + B u, y = C x + D u``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    @property
    def n_modes(self) -> int:
        return self.A.shape[0]

    def initial_state(self, n_runs: int) -> np.ndarray:
        return np.zeros((n_runs, self.n_modes))

    def stepper(self):
        At, Bt, Ct = self.A.T.copy(), self.B.T.copy(), self.C.T.copy()

        def advance(x, u):
            return x @ At + u @ Bt

        def observe(x):
            return x @ Ct

        return advance, observe

    def response(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        n_runs, _, n_t = u.shape
        x = np.zeros((n_runs, self.A.shape[0]))
        y = np.empty((n_runs, self.C.shape[0], n_t))
        At, Bt, Ct, Dt = self.A.T, self.B.T, self.C.T, self.D.T
        for k in range(n_t):
            y[:, :, k] = x @ Ct + u[:, :, k] @ Dt
            x = x @ At + u[:, :, k] @ Bt
        return y


@dataclass(frozen=True)
class _InputDecomposition:
    """What a realisation needs that depends on the inputs only: the states they reach, and ``Ad`` restricted
    to them in modal form (``V is None`` when it is not diagonalisable to round-off)."""

    keep: np.ndarray             # (n_states,) bool
    Ad: np.ndarray               # (n_keep, n_keep)
    Bd: np.ndarray               # (n_keep, n_u)
    lam: np.ndarray              # (n_keep,) complex
    V: np.ndarray | None         # (n_keep, n_keep) complex
    B_modal: np.ndarray | None   # V^-1 Bd, (n_keep, n_u) complex


class _DecompositionCache:
    """Memo of :class:`_InputDecomposition` per (model object, inputs).

    Every simulation asks for two or three realisations of the same model (gust path, loop, recording) and a
    stage runs many simulations on the same few models, so the eigen-decomposition is computed once per model
    and input set. Models are immutable (frozen dataclasses); an entry lives as long as its model object.
    """

    def __init__(self):
        self._entries: dict = {}

    def get(self, model: ASEModel, inputs: tuple[str, ...]) -> _InputDecomposition:
        key = (id(model), inputs)
        entry = self._entries.get(key)
        if entry is not None and entry[0]() is model:
            return entry[1]
        value = _decompose(model, inputs)
        self._entries[key] = (weakref.ref(model, lambda _ref, key=key: self._entries.pop(key, None)), value)
        return value


_DECOMPOSITIONS = _DecompositionCache()


def _decompose(model: ASEModel, inputs: tuple[str, ...]) -> _InputDecomposition:
    iu = np.atleast_1d(model.input_index(list(inputs)))
    # only the states these inputs can reach matter; the rest (e.g. the gust delay chain for flap inputs) is
    # exactly zero and would only spoil the eigen-decomposition
    keep = model.reachable_states(inputs)
    Ad = model.Ad[np.ix_(keep, keep)]
    Bd = model.Bd[keep][:, iu]
    lam, V, V_inv = _eigen_decomposition(Ad)
    return _InputDecomposition(keep=keep, Ad=Ad, Bd=Bd, lam=lam, V=V,
                               B_modal=None if V is None else V_inv @ Bd)


def modal_realisation(model: ASEModel, inputs: Sequence[str], outputs: Sequence[str]):
    """Diagonal realisation of the discrete ``model`` from ``inputs`` to ``outputs``, negligible modes dropped.

    Returns a :class:`ModalRealisation`, or a :class:`DenseRealisation` when ``Ad`` is not diagonalisable to
    round-off (checked by reconstructing ``Ad`` from its eigen-decomposition). The decomposition is computed
    once per model object and input set (see :class:`_DecompositionCache`).
    """
    inputs, outputs = tuple(inputs), tuple(outputs)
    iu = np.atleast_1d(model.input_index(list(inputs)))
    iy = np.atleast_1d(model.output_index(list(outputs)))
    dec = _DECOMPOSITIONS.get(model, inputs)
    C, D = model.C[iy][:, dec.keep], model.D[np.ix_(iy, iu)]
    if dec.V is None:
        return DenseRealisation(A=dec.Ad, B=dec.Bd, C=C, D=D, inputs=inputs, outputs=outputs)
    # LAPACK returns conjugate pairs exactly; keep the member with positive imaginary part, weight 2.
    lam = dec.lam
    kept = lam.imag >= 0
    weight = np.where(lam.imag > 0, 2.0, 1.0)[kept]
    poles = lam[kept]
    B_modal = dec.B_modal[kept]
    C_modal = (C @ dec.V)[:, kept] * weight
    gain_bound = (np.abs(C_modal).max(axis=0, initial=0.0) * np.abs(B_modal).max(axis=1, initial=0.0)
                  / np.maximum(1.0 - np.abs(poles), 1e-12))
    significant = gain_bound > NEGLIGIBLE_MODE * gain_bound.max(initial=0.0)
    return ModalRealisation(poles=poles[significant], B=B_modal[significant], C=C_modal[:, significant], D=D,
                            inputs=inputs, outputs=outputs)


def _eigen_decomposition(Ad: np.ndarray):
    """``(lam, V, V^-1)`` of ``Ad``, or ``(lam, None, None)`` when the decomposition does not reproduce ``Ad``."""
    lam, V = np.linalg.eig(Ad)
    try:
        V_inv = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return lam, None, None
    rebuilt = (V * lam) @ V_inv
    error = np.linalg.norm(rebuilt - Ad) / max(np.linalg.norm(Ad), 1e-300)
    if not np.isfinite(error) or error > MAX_RECONSTRUCTION_ERROR:
        return lam, None, None
    return lam, V, V_inv
