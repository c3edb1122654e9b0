"""The ASE state-space model file: one netCDF per airspeed, written by ``assemble``, read by everything after it.

Layout (this docstring is the format's documentation; ``docs/model.md`` links here)::

    dims    state, state_to (= state, for square matrices), input, output
    coords  state  (str)  state names, e.g. q01, qd01, lag_q01_1, lag_flap1_1, gust01, act1
            input  (str)  gust_angle, flap1_cmd .. flap4_cmd
            output (str)  q01.., qd01.., qdd01.., acc_1a .. acc_5b, Fx Fy Fz Mx My Mz, flap1 .. flap4
            input_units(input), output_units(output), state_group(state)
    vars    A(state, state_to), B(state, input), C(output, state), D(output, input)       continuous
            Ad(state, state_to), Bd(state, input)                                          zero-order hold, Ts = dt_s
    attrs   format_version, airspeed_ms, air_density_kgm3, dt_s, n_modes, n_lags, state_breakdown (JSON),
            source, config_hash, created_by

The continuous model is x' = A x + B u, y = C x + D u; the discrete one x[k+1] = Ad x[k] + Bd u[k],
y[k] = C x[k] + D u[k] (ZOH keeps C and D). Units: SI and radians; the gust input is the gust angle
alpha_G = w_G / U_inf [rad] (paper Eq. 7).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import xarray as xr

from pipeline.io.atomic import write_netcdf
from pipeline.io.errors import InputError, MissingInputError

FORMAT_VERSION = "1.0"

SENSOR_NAMES = tuple(f"{station}{side}" for station in range(1, 6) for side in "ab")
"""The ten accelerometer stations 1a .. 5b (a: near the leading edge, b: near the trailing edge)."""

ROOT_LOAD_NAMES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
"""Six root-balance loads; Mx is the wing-root bending moment (WRBM), My the root torsion moment."""

FLAP_NAMES = ("flap1", "flap2", "flap3", "flap4")
"""Trailing-edge flaps, numbered from root to tip (flap4 is nearest the tip)."""


class NamedSignals:
    """Look-ups of named inputs and outputs for a model with ``inputs`` and ``outputs`` name tuples (the ASE
    model, and the implementation loop of :mod:`pipeline.sim.implementation_loop`)."""

    def input_index(self, names: str | Sequence[str]) -> np.ndarray | int:
        """Index (or indices) of named inputs."""
        return _index(self.inputs, names, "input")

    def output_index(self, names: str | Sequence[str]) -> np.ndarray | int:
        """Index (or indices) of named outputs."""
        return _index(self.outputs, names, "output")


@dataclass(frozen=True)
class ASEModel(NamedSignals):
    """A linear aeroservoelastic model with named signals, continuous and ZOH-discrete.

    Shapes: ``A, Ad`` (n_x, n_x); ``B, Bd`` (n_x, n_u); ``C`` (n_y, n_x); ``D`` (n_y, n_u).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    dt: float
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    input_units: tuple[str, ...]
    output_units: tuple[str, ...]
    state_groups: tuple[str, ...]
    airspeed: float
    attrs: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def reachable_states(self, inputs: Sequence[str]) -> np.ndarray:
        """Boolean mask of the states that the named inputs can drive (structurally, through the exact zeros of
        the continuous ``A`` and ``B``). The gust states, for example, are not reachable from the flap commands;
        dropping them from the flap path is exact and removes the defective gust delay chain."""
        iu = np.atleast_1d(self.input_index(list(inputs)))
        reached = np.any(self.B[:, iu] != 0.0, axis=1)
        influence = self.A != 0.0  # influence[i, j]: state j drives state i
        while True:
            grown = reached | np.any(influence[:, reached], axis=1)
            if np.array_equal(grown, reached):
                return reached
            reached = grown

    def state_breakdown(self) -> dict[str, int]:
        """Number of states per group (structure, modal lags, flap lags, gust, actuators)."""
        groups: dict[str, int] = {}
        for g in self.state_groups:
            groups[g] = groups.get(g, 0) + 1
        return groups

    # ---- conversions ----------------------------------------------------------------------------------
    def to_statespace(self, discrete: bool = True, inputs: Sequence[str] | None = None,
                      outputs: Sequence[str] | None = None):
        """The model (or a named sub-system) as a :class:`control.StateSpace`, with signal names."""
        import control

        iu = np.arange(len(self.inputs)) if inputs is None else np.atleast_1d(self.input_index(list(inputs)))
        iy = np.arange(len(self.outputs)) if outputs is None else np.atleast_1d(self.output_index(list(outputs)))
        A, B = (self.Ad, self.Bd) if discrete else (self.A, self.B)
        return control.ss(A, B[:, iu], self.C[iy], self.D[np.ix_(iy, iu)], self.dt if discrete else 0,
                          inputs=[self.inputs[i] for i in iu], outputs=[self.outputs[i] for i in iy],
                          states=list(self.states))

    def frequency_response(self, freqs_hz: np.ndarray, inputs: Sequence[str], outputs: Sequence[str],
                           discrete: bool = False) -> np.ndarray:
        """Complex frequency response, shape (n_freq, n_outputs, n_inputs).

        Evaluated through the eigen-decomposition of the system matrix, ``C V (z - Lambda)^-1 V^-1 B + D``, which
        costs one decomposition for any number of frequencies; falls back to a linear solve per frequency when
        the eigenvectors are ill-conditioned.
        """
        iu = np.atleast_1d(self.input_index(list(inputs)))
        iy = np.atleast_1d(self.output_index(list(outputs)))
        w = 2 * np.pi * np.asarray(freqs_hz, dtype=float)
        A, B = (self.Ad, self.Bd) if discrete else (self.A, self.B)
        points = np.exp(1j * w * self.dt) if discrete else 1j * w
        return transfer_matrix(A, B[:, iu], self.C[iy], self.D[np.ix_(iy, iu)], points)

    def to_dataset(self) -> xr.Dataset:
        attrs = {
            "format_version": FORMAT_VERSION,
            "airspeed_ms": float(self.airspeed),
            "dt_s": float(self.dt),
            **{k: (json.dumps(v) if isinstance(v, (dict, list)) else v) for k, v in self.attrs.items()},
        }
        attrs["state_breakdown"] = json.dumps(self.state_breakdown())
        return xr.Dataset(
            {
                "A": (("state", "state_to"), self.A, {"description": "continuous system matrix", "units": "1/s"}),
                "B": (("state", "input"), self.B, {"description": "continuous input matrix", **_MIXED}),
                "C": (("output", "state"), self.C, {"description": "output matrix", **_MIXED}),
                "D": (("output", "input"), self.D, {"description": "feed-through matrix", **_MIXED}),
                "Ad": (("state", "state_to"), self.Ad, {"description": f"ZOH discrete system matrix, Ts={self.dt} s",
                                                        "units": "1"}),
                "Bd": (("state", "input"), self.Bd, {"description": "ZOH discrete input matrix", **_MIXED}),
            },
            coords={
                "state": list(self.states),
                "state_to": list(self.states),
                "input": list(self.inputs),
                "output": list(self.outputs),
                "input_units": ("input", list(self.input_units)),
                "output_units": ("output", list(self.output_units)),
                "state_group": ("state", list(self.state_groups)),
            },
            attrs=attrs,
        )


# CF units of a matrix whose entries have the units of its row and column signals (input_units, output_units).
_MIXED = {"units": "1", "comment": "mixed units: each entry has the units of its output (output_units) over its "
                                   "input (input_units); states are generalised coordinates"}


def _index(names: tuple[str, ...], wanted: str | Sequence[str], kind: str):
    lookup = {n: i for i, n in enumerate(names)}
    if isinstance(wanted, str):
        if wanted not in lookup:
            raise KeyError(f"unknown {kind} '{wanted}'; known: {', '.join(names)}")
        return lookup[wanted]
    missing = [w for w in wanted if w not in lookup]
    if missing:
        raise KeyError(f"unknown {kind}(s) {missing}; known: {', '.join(names)}")
    return np.array([lookup[w] for w in wanted], dtype=int)


def transfer_matrix(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``C (p I - A)^-1 B + D`` at the complex ``points`` (``s = j w`` or ``z = exp(j w dt)``): (n_p, n_y, n_u).

    One eigen-decomposition serves every point, ``C V (p - Lambda)^-1 V^-1 B + D``; where the eigenvectors are
    ill-conditioned (a defective ``A``, e.g. the gust penetration-delay chain) the complex Schur form
    ``A = Z T Z^H`` (unitary ``Z``, so no conditioning is lost) serves instead: ``C Z (p I - T)^-1 Z^H B + D``,
    one triangular solve per point (O(n^2) against a general solve's O(n^3): 0.08 vs 1.7 ms per point on a
    255-state model, one thread). Written here rather than with python-control's ``frequency_response``
    because that one solves per point (or needs slycot) and the pipeline evaluates thousands of points on
    250-state models.
    """
    points = np.asarray(points, dtype=complex)
    if A.shape[0] == 0:
        return np.broadcast_to(np.asarray(D, dtype=complex), (len(points),) + D.shape).copy()
    if len(points) * A.shape[0] ** 2 >= _MEMO_MIN_WORK:
        # seconds of work, repeated by every stage that analyses the same loop: the pipeline-wide memo
        # (pipeline.io.response_cache: keyed by the inputs' bytes, returns the very same array)
        from pipeline.io.response_cache import memoised

        A, B, C, D = (np.asarray(M) for M in (A, B, C, D))
        return memoised(lambda: _transfer_matrix(A, B, C, D, points), A, B, C, D, points)
    return _transfer_matrix(A, B, C, D, points)


_MEMO_MIN_WORK = 1000 * 100**2      # points x states^2 above which a response is memoised (~1 s and more)


def _transfer_matrix(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, points: np.ndarray) -> np.ndarray:
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8:
        return np.einsum("yn,fn,nu->fyu", C @ V, 1.0 / (points[:, None] - lam[None, :]), np.linalg.solve(V, B)) + D
    from scipy.linalg import get_lapack_funcs, schur

    T, Z = schur(A, output="complex")
    CZ, ZhB = C @ Z, Z.conj().T @ B
    shifted, diagonal = -T, np.diag_indices(A.shape[0])
    minus_eigenvalues = -np.diag(T)
    # LAPACK's triangular solve called as scipy.linalg.solve_triangular calls it for a C-ordered upper-triangular
    # matrix (its transpose, lower, transposed solve): the same bits without the wrapper's per-call checks, which
    # cost a quarter of the loop at 20 000 points
    trtrs, = get_lapack_funcs(("trtrs",), (shifted, ZhB))
    out = np.empty((len(points),) + D.shape, dtype=complex)
    for i, p in enumerate(points):
        shifted[diagonal] = p + minus_eigenvalues
        x, info = trtrs(shifted.T, ZhB, lower=1, trans=1, unitdiag=0)
        if info != 0:
            raise np.linalg.LinAlgError(f"transfer_matrix: singular at the point {p} (a pole on the evaluation grid)")
        out[i] = CZ @ x + D
    return out


def discretise_zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold ``(Ad, Bd)`` of ``x' = A x + B u`` at the sample time ``dt`` [s] (exact for piecewise-
    constant ``u``): :func:`scipy.signal.cont2discrete` (``method="zoh"``, the exponential of the augmented matrix
    ``[[A, B], [0, 0]] dt``), the same bits as the hand-written exponential it replaced (test)."""
    from scipy.signal import cont2discrete

    n, m = B.shape
    Ad, Bd, _, _, _ = cont2discrete((A, B, np.zeros((0, n)), np.zeros((0, m))), dt, method="zoh")
    return Ad, Bd


def save_ase_model(model: ASEModel, path: str | Path) -> None:
    """Write ``model`` to netCDF atomically."""
    write_netcdf(model.to_dataset(), path)


def load_ase_model(path: str | Path) -> ASEModel:
    """Read and validate an ASE model file written by :func:`save_ase_model` (or by hand in that layout)."""
    path = Path(path)
    if not path.exists():
        raise MissingInputError(path, "(file)", "an ASE model netCDF written by the assemble stage", "no such file")
    with xr.open_dataset(path, engine="netcdf4") as ds:
        ds = ds.load()
    for name in ("A", "B", "C", "D", "Ad", "Bd"):
        if name not in ds:
            raise InputError(path, name, "a state-space matrix variable", "missing")
        if not np.all(np.isfinite(ds[name].values)):
            raise InputError(path, name, "finite values", "NaN or Inf")
    if "dt_s" not in ds.attrs or "airspeed_ms" not in ds.attrs:
        raise InputError(path, "attrs", "dt_s and airspeed_ms attributes", str(sorted(ds.attrs)))
    attrs = dict(ds.attrs)
    for key in ("state_breakdown",):
        if key in attrs and isinstance(attrs[key], str):
            attrs[key] = json.loads(attrs[key])
    return ASEModel(
        A=ds["A"].values, B=ds["B"].values, C=ds["C"].values, D=ds["D"].values,
        Ad=ds["Ad"].values, Bd=ds["Bd"].values, dt=float(ds.attrs["dt_s"]),
        states=tuple(str(s) for s in ds["state"].values),
        inputs=tuple(str(s) for s in ds["input"].values),
        outputs=tuple(str(s) for s in ds["output"].values),
        input_units=tuple(str(s) for s in ds["input_units"].values),
        output_units=tuple(str(s) for s in ds["output_units"].values),
        state_groups=tuple(str(s) for s in ds["state_group"].values),
        airspeed=float(ds.attrs["airspeed_ms"]),
        attrs={k: v for k, v in attrs.items() if k not in ("dt_s", "airspeed_ms")},
    )


def model_path(models_dir: str | Path, airspeed_ms: float) -> Path:
    """Conventional file name of the model at one airspeed: ``<dir>/ase_30ms.nc``."""
    return Path(models_dir) / f"ase_{airspeed_ms:g}ms.nc"
