"""Physical sanity of a wing model before anything is trained on it (issue 23).

The raw-matrix reader checks what a file format can say (shapes, symmetry, definiteness, finiteness); these
checks say whether the matrices describe a wing: natural frequencies and the gust response within configurable
plausibility bounds (``model.sanity``), an RFA that fits (``model.rfa.max_rel_error``), enough reduced
frequencies for the requested lag terms, a stable plant at the design airspeed (unless
``model.sanity.allow_unstable_design``), and numerical failures inside the model chain reported as bad input
naming the file and the matrices that fed the failing step. Every check raises
:class:`~pipeline.io.errors.InputError` (or :class:`~pipeline.io.errors.ConfigError` for the bound itself),
before the stage writes anything.
"""

from __future__ import annotations

import contextlib
import math
from typing import Iterator, Mapping

import numpy as np
import scipy.linalg

from pipeline.io.errors import InputError

# the failures a numerical step raises on numbers it cannot compute with (LinAlgError is a ValueError)
NUMERICAL_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


def natural_frequencies_hz(Kff: np.ndarray, Mff: np.ndarray) -> np.ndarray:
    """Wind-off natural frequencies [Hz] of the modal model (``Kff`` [N m / generalised coordinate^2], ``Mff``
    positive definite), ascending; a negative eigenvalue (numerically) counts as 0 Hz."""
    eigenvalues = scipy.linalg.eigh(np.asarray(Kff, float), np.asarray(Mff, float), eigvals_only=True)
    return np.sqrt(np.clip(eigenvalues, 0.0, None)) / (2 * np.pi)


def check_natural_frequencies(source: str, Kff: np.ndarray, Mff: np.ndarray, bounds_hz) -> np.ndarray:
    """Every wind-off mode within ``bounds_hz`` = [min, max] (``model.sanity.mode_hz``): refuses zero or absurd
    stiffness (a clamped wing has no 0 Hz mode; 1e75 Hz is a unit or exponent error). Returns the frequencies."""
    low, high = (float(b) for b in bounds_hz)
    with numerical_step(source, "the wind-off modes", {"Kff": Kff, "Mff": Mff}):
        f = natural_frequencies_hz(Kff, Mff)
    bad = np.flatnonzero(~np.isfinite(f) | (f < low) | (f > high))
    if bad.size:
        i = int(bad[0])
        raise InputError(source, "Kff", f"stiffness giving natural frequencies in [{low:g}, {high:g}] Hz "
                         f"(model.sanity.mode_hz) with Mff", f"{f[i]:.4g} Hz for mode {i + 1} of {f.size} "
                         f"({bad.size} outside; range {f.min():.4g} to {f.max():.4g} Hz)")
    return f


def check_reduced_frequencies(source: str, k: np.ndarray, n_lags: int) -> None:
    """A least-squares Roger fit of ``3 + n_lags`` real coefficients per element needs that many equations:
    one at k = 0 and two (real, imaginary) at every k > 0."""
    k = np.asarray(k, float).ravel()
    n_positive = int(np.sum(k > 0))
    need = max(1, math.ceil((3 + n_lags - 1) / 2))
    if n_positive < need:
        raise InputError(source, "kred", f"at least {need} reduced frequencies above 0 for the {n_lags} lag terms "
                         f"of model.rfa (3 + {n_lags} coefficients per element; fewer lags: model.rfa.n_lags, "
                         "model.rfa.gust_n_lags)", f"{n_positive} ({k.tolist()})")


def check_rfa_error(source: str, errors: Mapping, k: np.ndarray, bound: float,
                    matrices: Mapping[str, np.ndarray] | None = None) -> None:
    """The RFA's largest relative error (per column group and k) within ``bound`` (``model.rfa.max_rel_error``);
    a non-finite error (the fit overflowed) is reported as in :func:`numerical_step`, naming ``matrices``."""
    worst = float(errors["max_rel_error"])
    if math.isfinite(worst) and worst <= bound:
        return
    if not math.isfinite(worst) and matrices:
        check_finite(source, "the rational function approximation", matrices, {"RFA error": np.array(worst)})
    name, per_k = max(((n, np.asarray(e["per_k"], float)) for n, e in errors.items() if isinstance(e, dict)),
                      key=lambda item: np.nanmax(item[1]) if np.any(np.isfinite(item[1])) else np.inf)
    at = int(np.nanargmax(per_k)) if np.any(np.isfinite(per_k)) else 0
    raise InputError(source, "Qjj (rational function approximation)",
                     f"a fit within model.rfa.max_rel_error = {bound:g} (more lag terms: model.rfa.n_lags, or more "
                     "reduced frequencies in kred)",
                     f"{worst:.4g} (the {name} columns at k = {float(np.asarray(k).ravel()[at]):g})")


def check_design_model(source: str, model, airspeed: float, wrbm_p2p_nm: float, flap_authority: Mapping[str, float],
                       sanity) -> None:
    """The design-airspeed plant: its open-loop peak-to-peak WRBM [N m] of the one-generator harmonic gust within
    ``sanity.wrbm_p2p_nm`` and every flap's |WRBM / command| [N m/rad] (``flap_authority``) within
    ``sanity.flap_authority_nm_per_rad`` (checked first: absurd aerodynamic matrices show there, by name), and
    stable (continuous ``A``: no eigenvalue with a positive real part beyond the numerical band) unless
    ``sanity.allow_unstable_design``."""
    low, high = (float(b) for b in sanity.wrbm_p2p_nm)
    if not (math.isfinite(wrbm_p2p_nm) and low <= wrbm_p2p_nm <= high):
        raise InputError(source, "Qjj, PHIgf (gust -> WRBM)",
                         f"an open-loop peak-to-peak WRBM of the one-generator harmonic gust in [{low:g}, {high:g}] "
                         f"N m (model.sanity.wrbm_p2p_nm) at {airspeed:g} m/s", f"{wrbm_p2p_nm:.4g} N m")
    low, high = (float(b) for b in sanity.flap_authority_nm_per_rad)
    for flap, gain in flap_authority.items():
        if not (math.isfinite(gain) and low <= gain <= high):
            raise InputError(source, "D1jc, D2jc, panel_flap (flap -> WRBM)",
                             f"every flap's |WRBM / command| at the reference frequency in [{low:g}, {high:g}] N m/rad "
                             f"(model.sanity.flap_authority_nm_per_rad) at {airspeed:g} m/s", f"{gain:.4g} for {flap}")
    with numerical_step(source, f"the eigenvalues of the {airspeed:g} m/s model", {"A": model.A}):
        eigenvalues = np.linalg.eigvals(model.A)
    scale = max(1.0, float(np.abs(eigenvalues).max()))
    unstable = eigenvalues[eigenvalues.real > 1e-9 * scale]
    if unstable.size and not sanity.allow_unstable_design:
        worst = unstable[np.argmax(unstable.real)]
        raise InputError(source, f"the ASE model at the design airspeed flow.airspeed_ms = {airspeed:g} m/s",
                         "a stable plant to train a controller on (to study unstable plants on purpose, e.g. "
                         "flutter suppression: model.sanity.allow_unstable_design=true)",
                         f"{unstable.size} unstable pole(s), the worst {worst.real:.4g} "
                         f"{'+' if worst.imag >= 0 else '-'} {abs(worst.imag):.4g}j 1/s "
                         f"({abs(worst.imag) / (2 * np.pi):.4g} Hz)")


@contextlib.contextmanager
def numerical_step(source: str, step: str, matrices: Mapping[str, np.ndarray]) -> Iterator[None]:
    """Turn a numerical failure inside ``step`` (no convergence, overflow, a singular system) into bad input
    naming the file and the largest of the ``matrices`` that fed it (huge but finite entries are the usual
    cause: a unit or exponent error)."""
    try:
        yield
    except NUMERICAL_ERRORS as error:
        raise InputError(source, ", ".join(matrices), f"matrices {step} can be computed from (finite and of a "
                         "physical size)", f"{type(error).__name__}: {error}; {_magnitudes(matrices)}") from None


def check_finite(source: str, step: str, matrices: Mapping[str, np.ndarray], results: Mapping[str, np.ndarray]
                 ) -> None:
    """Results of ``step`` that overflowed to inf/NaN (NumPy only warns) are bad input, named as in
    :func:`numerical_step`."""
    bad = [name for name, value in results.items() if not np.all(np.isfinite(np.asarray(value)))]
    if bad:
        raise InputError(source, ", ".join(matrices), f"matrices {step} can be computed from (finite and of a "
                         "physical size)", f"non-finite {', '.join(bad)}; {_magnitudes(matrices)}")


def _magnitudes(matrices: Mapping[str, np.ndarray]) -> str:
    sizes = {name: float(np.max(np.abs(np.asarray(m)))) if np.size(m) else 0.0 for name, m in matrices.items()}
    largest = max(sizes, key=sizes.get)
    return "largest entries " + ", ".join(f"|{n}| {v:.3g}" for n, v in sizes.items()) + f" (check {largest})"
