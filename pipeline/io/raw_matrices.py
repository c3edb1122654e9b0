"""The raw-matrix file: the hand-off point between a wing model (ours, VarLoads, Nastran) and ``assemble``.

One MATLAB ``.mat`` file (v5, readable by ``scipy.io.loadmat`` and MATLAB) per wing, with Nastran-style
matrix names. A user with real matrices writes this file and points ``paths.raw_matrices`` at it; the
``demonstrator`` stage is then skipped. Sizes: f = retained modes, g = structural DOFs (6 per node, root node
included, order ux uy uz rx ry rz), j = aerodynamic panels of the half wing, c = 4 flaps, s = 10 accelerometers,
k = reduced frequencies. :data:`MATRIX_SPEC` is the documentation and the validation at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.io.atomic import atomic_path
from pipeline.io.errors import InputError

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
        raise InputError(path, "(file)", "a raw-matrix .mat file", "no such file")
    try:
        raw = loadmat(path, squeeze_me=False)
    except Exception as exc:  # scipy raises several types for corrupt files
        raise InputError(path, "(file)", "a MATLAB v5 .mat file", f"unreadable ({exc})") from exc
    meta = {k.removeprefix("meta_"): str(np.squeeze(v)) for k, v in raw.items() if k.startswith("meta_")}
    matrices = {}
    for name, spec in MATRIX_SPEC.items():
        if name not in raw:
            continue
        value = np.asarray(raw[name])
        ndim = len(spec.shape)
        # loadmat returns at least 2-D arrays: squeeze the singleton dimensions of vectors and scalars
        if ndim < 2:
            value = value.reshape(-1) if ndim == 1 else value.reshape(())
        matrices[name] = value
    validate_raw_matrices(matrices, str(path))
    return RawMatrices(m=matrices, meta=meta, source=str(path))


def validate_raw_matrices(m: dict[str, np.ndarray], source: str) -> None:
    """Check presence, shapes, finiteness, symmetry and definiteness; raise :class:`InputError`."""
    for name, spec in MATRIX_SPEC.items():
        if spec.required and name not in m:
            raise InputError(source, name, f"matrix of shape {spec.shape} ({spec.meaning})", "missing")
    sizes = {
        "f": m["Mff"].shape[0] if np.ndim(m["Mff"]) == 2 else -1,
        "g": np.shape(m["PHIgf"])[0] if np.ndim(m["PHIgf"]) == 2 else -1,
        "j": np.shape(m["xj"])[0] if np.ndim(m["xj"]) == 1 else -1,
        "c": np.shape(m["D1jc"])[1] if np.ndim(m["D1jc"]) == 2 else -1,
        "s": np.shape(m["Tsg"])[0] if np.ndim(m["Tsg"]) == 2 else -1,
        "k": np.shape(m["kred"])[0] if np.ndim(m["kred"]) == 1 else -1,
        "n": np.shape(m["grid_g"])[0] if np.ndim(m["grid_g"]) == 2 else -1,
    }
    for name, value in m.items():
        spec = MATRIX_SPEC.get(name)
        if spec is None:
            continue
        expected = tuple(_dim(d, sizes) for d in spec.shape)
        if np.shape(value) != expected:
            raise InputError(source, name, f"shape {expected} {spec.shape}", f"shape {np.shape(value)}")
        if not np.all(np.isfinite(value)):
            raise InputError(source, name, "finite values", "NaN or Inf")
    if sizes["g"] != 6 * sizes["n"]:
        raise InputError(source, "PHIgf", f"6 DOFs per node of grid_g (6 x {sizes['n']} rows)", f"{sizes['g']} rows")
    if sizes["c"] != 4 or sizes["s"] != 10:
        raise InputError(source, "D1jc/Tsg", "4 flaps and 10 accelerometers", f"{sizes['c']} flaps, {sizes['s']} sensors")
    for name in ("Mff", "Kff", "Mgg"):
        a = np.asarray(m[name], dtype=float)
        scale = np.max(np.abs(a)) or 1.0
        if np.max(np.abs(a - a.T)) > 1e-8 * scale:
            raise InputError(source, name, "a symmetric matrix", f"asymmetry {np.max(np.abs(a - a.T)):.3g}")
        eig = np.linalg.eigvalsh(0.5 * (a + a.T))
        if name == "Mff" and eig.min() <= 1e-12 * scale:
            raise InputError(source, name, "a positive definite matrix", f"smallest eigenvalue {eig.min():.3g}")
        if name in ("Kff", "Mgg") and eig.min() < -1e-9 * scale:
            raise InputError(source, name, "a positive semi-definite matrix", f"smallest eigenvalue {eig.min():.3g}")
    k = np.asarray(m["kred"], dtype=float)
    if k[0] != 0.0 or np.any(np.diff(k) <= 0):
        raise InputError(source, "kred", "strictly increasing reduced frequencies starting at 0", str(k.tolist()))
    if float(m["cref"]) <= 0:
        raise InputError(source, "cref", "a positive reference chord", str(float(m["cref"])))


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
