"""The raw-matrix file: the hand-off point between a wing model (ours, VarLoads, Nastran) and ``assemble``.

One MATLAB ``.mat`` file (v5, readable by ``scipy.io.loadmat`` and MATLAB) per wing, with Nastran-style
matrix names, declared by ``format_version`` (required) and ``format_name`` (optional). A user with real matrices
writes this file and selects it with ``model.source=file`` and ``paths.raw_matrices``; the ``demonstrator`` stage
is then not part of ``dvc.yaml``. Sizes: f = retained modes, g = structural DOFs (6 per node, root node
included, order ux uy uz rx ry rz), j = aerodynamic panels of the half wing, c = 4 flaps, s = 10 accelerometers,
k = reduced frequencies. :data:`MATRIX_SPEC` is the documentation and the validation at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.io.atomic import atomic_path
from pipeline.io.errors import InputError, MissingInputError
from pipeline.io.formats import check_format, shape_problem, shape_words

FORMAT_NAME = "gla-raw-matrices"
FORMAT_VERSION = "1.0"


@dataclass(frozen=True)
class MatrixSpec:
    shape: tuple[str, ...]  # symbolic dims: f, g, j, c, s, k, n (nodes), '3j', or an integer as text
    units: str
    meaning: str
    required: bool = True


MATRIX_SPEC: dict[str, MatrixSpec] = {
    "Mff": MatrixSpec(("f", "f"), "kg m^2 (generalised)", "modal mass matrix (identity for mass-normalised modes)"),
    "Kff": MatrixSpec(("f", "f"), "N m (generalised)", "modal stiffness matrix, diag(omega^2) for normalised modes"),
    "Bff": MatrixSpec(("f", "f"), "N m s (generalised)", "modal (structural) damping matrix"),
    "PHIgf": MatrixSpec(("g", "f"), "m or rad per modal unit", "mode shapes on the structural grid"),
    "Mgg": MatrixSpec(("g", "g"), "kg, kg m, kg m^2", "structural mass matrix of the g-set (force summation)"),
    "grid_g": MatrixSpec(("n", "3"), "m", "structural node positions (node 0 is the clamped root)"),
    "Qjj": MatrixSpec(("k", "j", "j"), "1", "DLM AIC: pressure jump Delta c_p per normalised downwash, half wing "
                      "at the wall (mirrored and folded), one matrix per reduced frequency"),
    "kred": MatrixSpec(("k",), "1", "reduced frequencies k = omega c_ref / (2 U), strictly increasing from 0"),
    "cref": MatrixSpec((), "m", "reference chord of the reduced frequency"),
    "mach": MatrixSpec((), "1", "Mach number of the AICs"),
    "Tkg": MatrixSpec(("3j", "g"), "1, m", "spline: translations of the panels' load points from g-set DOFs "
                      "(its transpose moves panel forces to the structure)"),
    "Skj": MatrixSpec(("3j", "j"), "m^2", "panel force per unit Delta c_p and dynamic pressure (area x normal)"),
    "D1jg": MatrixSpec(("j", "g"), "1/m, 1", "downwash from structural displacement: w_j = (D1jg + i k D2jg) u_g"),
    "D2jg": MatrixSpec(("j", "g"), "1/m, 1", "downwash from structural velocity, per unit reduced frequency"),
    "D1jc": MatrixSpec(("j", "c"), "1/rad", "downwash from flap deflection (trailing edge down positive)"),
    "D2jc": MatrixSpec(("j", "c"), "1/rad", "downwash from flap rate, per unit reduced frequency"),
    "xj": MatrixSpec(("j",), "m", "x of each panel's control point: gust penetration delay x_j / U"),
    "Tsg": MatrixSpec(("s", "g"), "1, m", "vertical displacement at the ten accelerometers from g-set DOFs"),
    "Rwr": MatrixSpec(("6", "g"), "1, m", "force summation to the root balance [Fx Fy Fz Mx My Mz]"),
    "aero_corners": MatrixSpec(("j", "4", "3"), "m", "panel corners (for plots)", required=False),
    "panel_flap": MatrixSpec(("j",), "1", "flap index 0..3 of each panel, -1 for the fixed wing", required=False),
    "sensor_xyz": MatrixSpec(("s", "3"), "m", "accelerometer positions (for plots)", required=False),
    "Kgg": MatrixSpec(("g", "g"), "N/m, N, N m", "structural stiffness matrix of the g-set", required=False),
}


@dataclass(frozen=True)
class RawMatrices:
    """Validated raw matrices; ``m`` maps matrix names to arrays, ``meta`` holds the file's string attributes."""

    m: dict[str, np.ndarray]
    meta: dict[str, str]
    source: str

    def __getitem__(self, name: str) -> np.ndarray:
        return self.m[name]

    @property
    def n_modes(self) -> int:
        return self.m["Mff"].shape[0]


# MAT v5 files start with 116 bytes of free text; scipy puts the creation time there, which would make two
# runs of the same stage write different bytes (and DVC see a changed output). Ours is fixed.
MAT_HEADER_TEXT = b"MATLAB 5.0 MAT-file, written by pipeline.io.raw_matrices"


def save_raw_matrices(matrices: dict[str, np.ndarray], path: str | Path, meta: dict[str, str]) -> None:
    """Validate and write the raw matrices to a ``.mat`` file atomically; the same matrices give the same bytes."""
    from scipy.io import savemat

    validate_raw_matrices(matrices, str(path))
    payload = dict(matrices)
    payload["format_name"] = FORMAT_NAME
    payload["format_version"] = FORMAT_VERSION
    for key, value in meta.items():
        payload[f"meta_{key}"] = str(value)
    with atomic_path(path, suffix=".mat") as tmp:
        savemat(tmp, payload, do_compression=True, oned_as="column")
        with open(tmp, "r+b") as fh:
            fh.write(MAT_HEADER_TEXT.ljust(116, b" "))


def load_raw_matrices(path: str | Path) -> RawMatrices:
    """Read and validate a raw-matrix file; every problem names the file, the matrix and the expectation."""
    from scipy.io import loadmat

    path = Path(path)
    if not path.exists():
        raise MissingInputError(path, "(file)", "a raw-matrix .mat file", "no such file")
    try:
        raw = loadmat(path, squeeze_me=False)
    except Exception as exc:  # scipy raises several types for corrupt files
        raise InputError(path, "(file)", "a MATLAB v5 .mat file", f"unreadable ({exc})") from exc
    check_format(path, _mat_text(raw["format_name"]) if "format_name" in raw else None,
                 _mat_text(raw["format_version"]) if "format_version" in raw else None,
                 FORMAT_NAME, FORMAT_VERSION, "docs/formats/raw_matrices.md")
    meta = {k.removeprefix("meta_"): _mat_text(v) for k, v in raw.items() if k.startswith("meta_")}
    matrices = {}
    for name, spec in MATRIX_SPEC.items():
        if name not in raw:
            continue
        value = np.asarray(raw[name])
        ndim = len(spec.shape)
        # loadmat returns at least 2-D arrays: squeeze the singleton dimensions of vectors and scalars (only
        # those: a matrix where a vector belongs must fail the shape check, not be flattened into one)
        if ndim < 2 and sum(n > 1 for n in value.shape) <= ndim:
            value = value.reshape(-1) if ndim == 1 else value.reshape(())
        matrices[name] = value
    matrices = validate_raw_matrices(matrices, str(path))
    return RawMatrices(m=matrices, meta=meta, source=str(path))


def _mat_text(value) -> str:
    """A MATLAB character array (as loadmat returns it) as a Python string."""
    value = np.asarray(value)
    if value.dtype.kind in "US":
        return "".join(str(v) for v in value.ravel()).strip()
    return str(np.squeeze(value))


# Which matrix defines each size (checked first; every other shape is compared with these). The flap and
# sensor counts are fixed by the format.
DIM_WORDS = {"f": "modes", "g": "structural DOFs", "n": "structural nodes", "j": "aerodynamic panels",
             "c": "flaps", "s": "accelerometers", "k": "reduced frequencies", "3j": "3 per panel"}
_SIZE_ANCHORS = {"f": "Mff", "g": "Mgg", "n": "grid_g", "j": "xj", "k": "kred"}
N_FLAPS, N_SENSORS = 4, 10
COMPLEX_MATRICES = ("Qjj",)
SYMMETRY_TOLERANCE = 1e-8    # relative to the largest entry
DEFINITENESS_TOLERANCE = 1e-9  # smallest eigenvalue relative to the largest entry


def validate_raw_matrices(m: dict[str, np.ndarray], source: str) -> dict[str, np.ndarray]:
    """Check presence, types, shapes, finiteness and physics; raise :class:`InputError` naming the matrix.

    Returns the matrices as float arrays (complex for ``Qjj``). Checks, in order: every required matrix is
    present; values are real numbers (not text, not complex -- except ``Qjj``); the sizes f, g, n, j, k taken
    from ``Mff``, ``Mgg``, ``grid_g``, ``xj``, ``kred`` are consistent (g = 6 n) and every matrix has its shape
    (with the expected shape in words); all values are finite; ``Mff`` is symmetric positive definite, ``Kff`` and
    ``Mgg`` symmetric positive semi-definite, ``Bff`` dissipative (its symmetric part positive semi-definite),
    ``Kgg`` symmetric; ``kred`` increases strictly from 0; ``cref`` > 0; 0 <= ``mach`` < 1.
    """
    for name, spec in MATRIX_SPEC.items():
        if spec.required and name not in m:
            raise InputError(source, name, f"a matrix of shape {' x '.join(spec.shape) or 'scalar'} "
                                           f"({spec.meaning})", "missing")
    m = {name: _numeric(source, name, value) for name, value in m.items() if name in MATRIX_SPEC}

    sizes = {"c": N_FLAPS, "s": N_SENSORS}
    for symbol, name in _SIZE_ANCHORS.items():
        spec = MATRIX_SPEC[name]
        value = m[name]
        square = len(spec.shape) == 2 and spec.shape[0] == spec.shape[1]
        if np.ndim(value) != len(spec.shape) or (square and value.shape[0] != value.shape[1]):
            words = " x ".join(DIM_WORDS.get(d, d) for d in spec.shape)
            raise InputError(source, name, f"a {'square ' if square else ''}{len(spec.shape)}-D array ({words})",
                             shape_problem(np.shape(value), ()))
        sizes[symbol] = value.shape[0]
    if sizes["g"] != 6 * sizes["n"]:
        raise InputError(source, "Mgg", f"6 DOFs per node of grid_g: {6 * sizes['n']}x{6 * sizes['n']} "
                                        f"({sizes['n']} nodes)", shape_problem(m["Mgg"].shape, ()))
    for name, value in m.items():
        spec = MATRIX_SPEC[name]
        expected = tuple(_dim(d, sizes) for d in spec.shape)
        if np.shape(value) != expected:
            words = " x ".join(DIM_WORDS.get(d, d) for d in spec.shape)
            raise InputError(source, name, f"shape {shape_words(expected)} ({words})" if spec.shape else "a scalar",
                             shape_problem(np.shape(value), expected))
        bad = ~np.isfinite(value)
        if np.any(bad):
            first = np.unravel_index(np.argmax(bad), np.shape(value)) if np.ndim(value) else ()
            raise InputError(source, name, "finite values",
                             f"{int(bad.sum())} NaN or Inf, first at index {tuple(int(i) for i in first)}")

    _check_symmetric(source, m, "Mff", "positive definite", strict=True)
    _check_symmetric(source, m, "Kff", "positive semi-definite")
    _check_symmetric(source, m, "Mgg", "positive semi-definite")
    if "Kgg" in m:
        _check_symmetric(source, m, "Kgg", None)
    damping = m["Bff"]
    scale = float(np.max(np.abs(damping))) or 1.0
    smallest = float(np.linalg.eigvalsh(0.5 * (damping + damping.T)).min())
    if smallest < -DEFINITENESS_TOLERANCE * scale:
        raise InputError(source, "Bff", "non-negative damping (a symmetric part that is positive semi-definite)",
                         f"smallest eigenvalue {smallest:.4g} (negative damping feeds energy into the modes)")
    k = m["kred"]
    if k[0] != 0.0 or np.any(np.diff(k) <= 0):
        raise InputError(source, "kred", "strictly increasing reduced frequencies starting at 0",
                         str([float(f"{v:.6g}") for v in k]))
    if float(m["cref"]) <= 0:
        raise InputError(source, "cref", "a positive reference chord [m]", f"{float(m['cref']):g}")
    if not 0.0 <= float(m["mach"]) < 1.0:
        raise InputError(source, "mach", "a subsonic Mach number in [0, 1) (the DLM is subsonic)",
                         f"{float(m['mach']):g}")
    if "panel_flap" in m:
        flaps = m["panel_flap"]
        if np.any(flaps != np.round(flaps)) or np.any((flaps < -1) | (flaps >= N_FLAPS)):
            raise InputError(source, "panel_flap", f"integers -1 (fixed wing) or 0..{N_FLAPS - 1} (flap index)",
                             str(sorted(set(np.unique(flaps).tolist()))[:8]))
    return m


def _numeric(source: str, name: str, value) -> np.ndarray:
    """``value`` as a float array (complex for :data:`COMPLEX_MATRICES`); text, cells, structs or complex
    values where real ones belong are refused."""
    value = np.asarray(value)
    kind = value.dtype.kind
    if kind in "US":
        raise InputError(source, name, "numbers", f"text {_mat_text(value)[:40]!r}")
    if kind not in "biufc":
        raise InputError(source, name, "a numeric array",
                         f"a MATLAB {'cell array' if kind == 'O' else 'struct or other non-numeric value'}"
                         f" (dtype {value.dtype})")
    if kind == "c":
        if name in COMPLEX_MATRICES:
            return value.astype(complex)
        if np.any(value.imag != 0):
            worst = float(np.max(np.abs(value.imag)))
            raise InputError(source, name, "real values", f"complex values (largest imaginary part {worst:.3g})")
        value = value.real
    if name in COMPLEX_MATRICES:
        return value.astype(complex)
    return value.astype(float)


def _check_symmetric(source: str, m: dict, name: str, definiteness: str | None, strict: bool = False) -> None:
    a = m[name]
    scale = float(np.max(np.abs(a))) or 1.0
    asymmetry = float(np.max(np.abs(a - a.T)))
    if asymmetry > SYMMETRY_TOLERANCE * scale:
        i, j = np.unravel_index(np.argmax(np.abs(a - a.T)), a.shape)
        raise InputError(source, name, "a symmetric matrix",
                         f"asymmetry {asymmetry:.3g} at ({i}, {j}) (largest entry {scale:.3g})")
    if definiteness is None:
        return
    smallest = float(np.linalg.eigvalsh(0.5 * (a + a.T)).min())
    if smallest < -DEFINITENESS_TOLERANCE * scale or (strict and smallest <= DEFINITENESS_TOLERANCE * scale):
        raise InputError(source, name, f"a {definiteness} matrix", f"smallest eigenvalue {smallest:.4g}")


def _dim(symbol: str, sizes: dict[str, int]) -> int:
    if symbol.isdigit():
        return int(symbol)
    if symbol.startswith("3"):
        return 3 * sizes[symbol[1:]]
    return sizes[symbol]


def spec_markdown() -> str:
    """The matrix table of docs/formats/raw_matrices.md, generated from :data:`MATRIX_SPEC`."""
    lines = ["| name | shape | units | meaning | required |", "|---|---|---|---|---|"]
    for name, spec in MATRIX_SPEC.items():
        shape = " x ".join(spec.shape) if spec.shape else "scalar"
        lines.append(f"| `{name}` | {shape} | {spec.units} | {spec.meaning} | {'yes' if spec.required else 'no'} |")
    return "\n".join(lines)
