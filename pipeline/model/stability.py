"""Aeroelastic stability over airspeed: root loci, V-g and V-f diagrams, flutter and divergence speeds.

The eigenvalues of the aeroelastic system (structure + modal aerodynamic lags, flaps fixed; states ``[q, q',
lags]`` with the ``n`` modal coordinates first) are computed on an airspeed grid. The analysis is built so that
it cannot say the wrong thing:

- **Detection does not depend on tracking.** At every airspeed *every* eigenvalue is checked: an oscillatory
  root is unstable when its damping ratio ``zeta = -Re / |lambda|`` is below ``-damping_tolerance``, a real root
  when ``Re > damping_tolerance * omega_ref`` (``omega_ref``: the lowest non-zero wind-off frequency, at least
  1 rad/s). The tolerance keeps undamped, aerodynamically uncoupled modes (real parts of +-1e-14) from flipping
  the verdict; a system unstable at the first airspeed is reported as such (flutter or divergence "at or below"
  it), not missed for want of a sign change.
- **Tracking only names the mode.** Each structural root is followed from its wind-off mode by eigenvector
  correlation: the modal part of the eigenvectors at one airspeed is matched to the previous one by the modal
  assurance criterion (MAC), with a small penalty on the distance of the roots, solved as an assignment problem.
  Two modes with close frequencies therefore keep their identity where nearest-neighbour matching swaps them.
- **Aerodynamics outside their table are flagged.** A root whose reduced frequency ``k = omega b / U`` exceeds
  the largest tabulated ``k`` is extrapolated by the RFA; such points are listed per mode, and an instability
  found only there is reported as ``only_outside_aero_table`` rather than as flutter -- or silently dropped.
- **"Stable" is told from "not analysed".** The status strings of :class:`StabilityResult` say which.

Status values (``flutter_status``, ``divergence_status``):
``none_in_range`` (stable over the whole analysed range), ``found`` (onset inside the range, speed interpolated),
``at_or_below_first_airspeed`` (already unstable at the first airspeed: the onset is at or below it),
``only_outside_aero_table`` (flutter only where the aerodynamics are extrapolated), ``not_analysed`` (no root
inside the aerodynamic table at any airspeed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

DEFAULT_DAMPING_TOLERANCE = 1e-4
FREQUENCY_PENALTY = 0.5   # weight of the relative root distance next to (1 - MAC) in the tracking cost


@dataclass(frozen=True)
class StabilityResult:
    """Tracked roots and the verdict. Modes are numbered from 0 in order of wind-off frequency."""

    airspeeds: np.ndarray       # (n_U,) [m/s]
    roots: np.ndarray           # (n_U, n_modes) tracked complex roots of the structural modes [rad/s]
    max_real_root: np.ndarray   # (n_U,) largest real part among the real (non-oscillatory) roots [1/s]
    flutter_speed: float | None
    flutter_frequency_hz: float | None
    flutter_mode: int | None
    divergence_speed: float | None
    flutter_status: str = "none_in_range"
    divergence_status: str = "none_in_range"
    damping_tolerance: float = DEFAULT_DAMPING_TOLERANCE
    reduced_frequency: np.ndarray | None = None   # (n_U, n_modes) omega b / U of the tracked roots
    k_max: float | None = None
    unstable_outside_table: list[dict] = field(default_factory=list)

    @property
    def damping(self) -> np.ndarray:
        """Damping ratio zeta = -Re / |root| of each tracked mode, (n_U, n_modes)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return -self.roots.real / np.abs(self.roots)

    @property
    def frequency_hz(self) -> np.ndarray:
        return np.abs(self.roots.imag) / (2 * np.pi)

    @property
    def outside_table(self) -> np.ndarray:
        """(n_U, n_modes) True where a tracked root's reduced frequency exceeds the aerodynamic table."""
        if self.reduced_frequency is None or self.k_max is None:
            return np.zeros(self.roots.shape, dtype=bool)
        return self.reduced_frequency > self.k_max * (1 + 1e-9)

    def modes_outside_table(self) -> dict[str, list[float]]:
        """``{"mode05": [U_lo, U_hi]}``: the airspeed span [m/s] where each mode's k exceeds the table."""
        out = {}
        for m in range(self.roots.shape[1]):
            where = self.airspeeds[self.outside_table[:, m]]
            if where.size:
                out[f"mode{m + 1:02d}"] = [float(where.min()), float(where.max())]
        return out

    def metrics(self) -> dict:
        """The verdict as metrics (keys of ``metrics/model.json``; modes numbered from 1)."""
        return {
            "flutter_speed_ms": self.flutter_speed,
            "flutter_frequency_hz": self.flutter_frequency_hz,
            "flutter_mode": None if self.flutter_mode is None else self.flutter_mode + 1,
            "flutter_status": self.flutter_status,
            "divergence_speed_ms": self.divergence_speed,
            "divergence_status": self.divergence_status,
            "stability_range_ms": [float(self.airspeeds[0]), float(self.airspeeds[-1])],
            "stability_damping_tolerance": self.damping_tolerance,
            "stability_modes_outside_aero_table": self.modes_outside_table(),
            "stability_unstable_outside_aero_table": self.unstable_outside_table,
        }

    def summary(self) -> str:
        """One line per verdict, for logs and the command line."""
        U0, U1 = self.airspeeds[0], self.airspeeds[-1]
        lines = []
        if self.flutter_status == "found":
            lines.append(f"flutter at {self.flutter_speed:.1f} m/s, {2 * np.pi * self.flutter_frequency_hz:.1f} "
                         f"rad/s ({self.flutter_frequency_hz:.2f} Hz), mode {self._mode_text()}")
        elif self.flutter_status == "at_or_below_first_airspeed":
            lines.append(f"flutter at or below the first airspeed {U0:g} m/s (mode {self._mode_text()})")
        else:
            lines.append(f"flutter: {self.flutter_status.replace('_', ' ')} ({U0:g}-{U1:g} m/s)")
        if self.divergence_status in ("found", "at_or_below_first_airspeed"):
            lines.append(f"divergence at {'or below ' if self.divergence_status != 'found' else ''}"
                         f"{self.divergence_speed:.1f} m/s")
        else:
            lines.append(f"divergence: {self.divergence_status.replace('_', ' ')} ({U0:g}-{U1:g} m/s)")
        outside = self.modes_outside_table()
        if outside:
            lines.append("outside the aerodynamic table (k > %g, not analysed there): %s" % (
                self.k_max, ", ".join(f"{m} {lo:g}-{hi:g} m/s" for m, (lo, hi) in outside.items())))
        return "; ".join(lines)

    def _mode_text(self) -> str:
        return "untracked root" if self.flutter_mode is None else str(self.flutter_mode + 1)


def wind_off_modes(Mff: np.ndarray, Kff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undamped wind-off modes of ``K phi = omega^2 M phi``: ``(omega (n,) [rad/s] ascending, shapes (n, n))``
    with the shapes in the modal coordinates of the model (columns)."""
    from scipy.linalg import eigh

    w2, shapes = eigh(np.asarray(Kff, dtype=float), np.asarray(Mff, dtype=float))
    return np.sqrt(np.clip(w2, 0.0, None)), shapes


def _mac(reference: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Modal assurance criterion between the columns of ``reference`` (n, m) and ``vectors`` (n, p): (m, p)."""
    cross = np.abs(reference.conj().T @ vectors) ** 2
    norms = np.outer(np.sum(np.abs(reference) ** 2, axis=0), np.sum(np.abs(vectors) ** 2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        mac = np.where(norms > 0, cross / norms, 0.0)
    return np.nan_to_num(mac)


def track_structural_roots(system_at: Callable[[float], np.ndarray], airspeeds: np.ndarray,
                           wind_off_omega: np.ndarray, wind_off_shapes: np.ndarray | None = None,
                           ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Follow each structural root from its wind-off mode by eigenvector correlation.

    ``wind_off_shapes`` (n, n_modes): the modes in the model's modal coordinates (identity -- the default -- for
    uncoupled mass-normalised modes). Returns ``(roots (n_U, n_modes), max_real_root (n_U,), eigenvalues)``
    with every eigenvalue of every airspeed (for the tracking-independent checks).
    """
    from scipy.optimize import linear_sum_assignment

    omega = np.asarray(wind_off_omega, dtype=float)
    n_modes = len(omega)
    shapes = np.eye(n_modes) if wind_off_shapes is None else np.asarray(wind_off_shapes)
    previous_vectors = shapes.astype(complex)
    previous_roots = 1j * omega.astype(complex)
    omega_scale = max(float(omega[omega > 0].min()) if np.any(omega > 0) else 1.0, 1.0)
    roots = np.full((len(airspeeds), n_modes), np.nan + 0j)
    max_real = np.empty(len(airspeeds))
    all_eigenvalues = []
    for i, U in enumerate(airspeeds):
        eig, vectors = np.linalg.eig(system_at(float(U)))
        all_eigenvalues.append(eig)
        tol_imag = 1e-9 * max(1.0, float(np.abs(eig).max()))
        real_roots = eig[np.abs(eig.imag) <= tol_imag]
        max_real[i] = real_roots.real.max() if len(real_roots) else -np.inf
        candidates = np.flatnonzero(eig.imag >= -tol_imag)   # upper half plane and the real axis
        modal = vectors[:n_modes, candidates]
        mac = _mac(previous_vectors, modal)
        scale = np.maximum(np.abs(previous_roots), omega_scale)[:, None]
        distance = np.abs(eig[candidates][None, :] - previous_roots[:, None]) / scale
        cost = (1.0 - mac) + FREQUENCY_PENALTY * np.minimum(distance, 10.0)
        rows, cols = linear_sum_assignment(cost)
        for m, c in zip(rows, cols):
            roots[i, m] = eig[candidates[c]]
            previous_vectors[:, m] = modal[:, c]
            previous_roots[m] = eig[candidates[c]]
    return roots, max_real, all_eigenvalues


def _onset(x: np.ndarray, g: np.ndarray, first: int) -> float:
    """Airspeed where ``g`` (the unstable measure, > 0 = unstable) reaches 0 between ``first - 1`` and
    ``first``, interpolated linearly and kept inside that interval."""
    g0, g1 = g[first - 1], g[first]
    if not np.isfinite(g0) or g0 >= 0 or g1 <= g0:
        return float(x[first - 1]) if np.isfinite(g0) and g0 >= 0 else float(x[first])
    return float(x[first - 1] + (x[first] - x[first - 1]) * (-g0) / (g1 - g0))


def stability_analysis(system_at: Callable[[float], np.ndarray], airspeeds: np.ndarray,
                       wind_off_omega: np.ndarray, semi_chord: float | None = None,
                       k_max: float | None = None, damping_tolerance: float = DEFAULT_DAMPING_TOLERANCE,
                       wind_off_shapes: np.ndarray | None = None) -> StabilityResult:
    """Stability of ``system_at(U)`` (states ``[q, q', ...]``, ``n_modes`` modal coordinates first) over
    ``airspeeds`` [m/s], increasing and positive.

    ``wind_off_omega`` [rad/s] (and ``wind_off_shapes``, see :func:`track_structural_roots`) are the wind-off
    modes the roots are tracked from. With ``semi_chord`` [m] and ``k_max`` (the largest tabulated reduced
    frequency) given, roots beyond the table are flagged and instabilities found only there are not reported
    as flutter (status ``only_outside_aero_table``, listed in ``unstable_outside_table``).
    """
    airspeeds = np.asarray(airspeeds, dtype=float)
    if airspeeds.ndim != 1 or airspeeds.size == 0 or np.any(airspeeds <= 0) or np.any(np.diff(airspeeds) <= 0):
        raise ValueError(f"airspeeds must be positive and increasing, got {airspeeds.tolist()}")
    if not damping_tolerance >= 0:
        raise ValueError(f"damping_tolerance must be >= 0, got {damping_tolerance}")
    roots, max_real, eigenvalues = track_structural_roots(system_at, airspeeds, wind_off_omega, wind_off_shapes)
    omega = np.asarray(wind_off_omega, dtype=float)
    omega_ref = max(float(omega[omega > 0].min()) if np.any(omega > 0) else 1.0, 1.0)
    with_table = semi_chord is not None and k_max is not None

    def reduced(lam, U):
        return np.abs(lam.imag) * semi_chord / U if with_table else np.zeros(np.shape(lam))

    n_U = len(airspeeds)
    flutter_measure = np.full(n_U, -np.inf)   # max of -zeta over oscillatory roots inside the table
    flutter_root = np.full(n_U, np.nan + 0j)
    divergence_measure = np.full(n_U, -np.inf)
    unstable_outside: dict[int | None, dict] = {}
    any_inside = False
    for i, (U, eig) in enumerate(zip(airspeeds, eigenvalues)):
        tol_imag = 1e-9 * max(1.0, float(np.abs(eig).max()))
        oscillatory = eig[eig.imag > tol_imag]
        real = eig[np.abs(eig.imag) <= tol_imag]
        if real.size:
            divergence_measure[i] = float(real.real.max()) / omega_ref - damping_tolerance
        if not oscillatory.size:
            continue
        minus_zeta = oscillatory.real / np.abs(oscillatory)
        k = reduced(oscillatory, U)
        inside = (k <= k_max * (1 + 1e-9)) if with_table else np.ones(oscillatory.size, dtype=bool)
        tracked_inside = inside & _is_tracked(oscillatory, roots[i])
        any_inside |= bool(np.any(tracked_inside))
        if np.any(inside):
            j = np.flatnonzero(inside)[np.argmax(minus_zeta[inside])]
            flutter_measure[i] = minus_zeta[j] - damping_tolerance
            flutter_root[i] = oscillatory[j]
        for j in np.flatnonzero(~inside & (minus_zeta > damping_tolerance)):
            mode = _tracked_mode(oscillatory[j], roots[i])
            if mode not in unstable_outside:
                unstable_outside[mode] = {"mode": None if mode is None else mode + 1, "airspeed_ms": float(U),
                                          "frequency_hz": float(oscillatory[j].imag / (2 * np.pi)),
                                          "reduced_frequency": float(k[j])}

    flutter_speed = flutter_f = flutter_mode = None
    unstable = np.flatnonzero(flutter_measure > 0)
    if unstable.size:
        first = int(unstable[0])
        flutter_mode = _tracked_mode(flutter_root[first], roots[first])
        if first == 0:
            flutter_status, flutter_speed = "at_or_below_first_airspeed", float(airspeeds[0])
            flutter_f = float(flutter_root[0].imag / (2 * np.pi))
        else:
            flutter_status = "found"
            # Interpolate on the root that crosses: the measure over all roots is flat at 0 (or at -zeta of
            # another mode) wherever an undamped mode sits in the table, which would snap the onset to the grid.
            crossing = (roots[:, flutter_mode].real / np.abs(roots[:, flutter_mode]) if flutter_mode is not None
                        else flutter_measure + damping_tolerance)
            flutter_speed = _onset(airspeeds, crossing, first)
            if flutter_mode is not None:
                flutter_f = float(np.interp(flutter_speed, airspeeds[first - 1:first + 1],
                                            np.abs(roots[first - 1:first + 1, flutter_mode].imag)) / (2 * np.pi))
            else:
                flutter_f = float(flutter_root[first].imag / (2 * np.pi))
    elif unstable_outside:
        flutter_status = "only_outside_aero_table"
    elif with_table and not any_inside:
        flutter_status = "not_analysed"
    else:
        flutter_status = "none_in_range"

    divergence_speed = None
    diverging = np.flatnonzero(divergence_measure > 0)
    if diverging.size:
        first = int(diverging[0])
        if first == 0:
            divergence_status, divergence_speed = "at_or_below_first_airspeed", float(airspeeds[0])
        else:
            divergence_status = "found"
            divergence_speed = _onset(airspeeds, divergence_measure + damping_tolerance, first)
    else:
        divergence_status = "none_in_range"

    k_tracked = (np.abs(roots.imag) * semi_chord / airspeeds[:, None]) if with_table else None
    return StabilityResult(
        airspeeds, roots, max_real, flutter_speed, flutter_f, flutter_mode, divergence_speed,
        flutter_status=flutter_status, divergence_status=divergence_status, damping_tolerance=damping_tolerance,
        reduced_frequency=k_tracked, k_max=float(k_max) if with_table else None,
        unstable_outside_table=sorted(unstable_outside.values(), key=lambda d: d["airspeed_ms"]))


def _tracked_mode(root: complex, tracked: np.ndarray) -> int | None:
    """Index of the tracked mode whose root is ``root`` at this airspeed (None: not a tracked root)."""
    if not np.isfinite(root):
        return None
    hits = np.flatnonzero(np.isclose(tracked, root, rtol=1e-12, atol=0.0))
    return int(hits[0]) if hits.size else None


def _is_tracked(candidates: np.ndarray, tracked: np.ndarray) -> np.ndarray:
    return np.array([_tracked_mode(c, tracked) is not None for c in candidates], dtype=bool)
