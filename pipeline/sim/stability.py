"""Linearised stability of a policy in the loop (scenario 8): Jacobian at the origin, closed-loop poles, margins.

The policy is a static nonlinear map ``u = pi(y)``; near the trim point (no gust, flaps neutral) it acts as the
gain ``K = d pi / d y`` at ``y = 0`` (central finite differences on the controller itself, so any exported form
is analysed the same way). With the sampling convention of :mod:`pipeline.sim.engine` --
``y[k] = C x[k] + D u[k-1]``, ``u[k] = K y[k]`` -- the discrete closed loop has the state ``[x; u_prev]``.

Margins are loop-at-a-time at the flap command of a single-command policy: the loop is broken between the policy
output and the model's flap command, ``L(z) = -K G(z)`` with ``G`` the model from flap command to the observed
signals, so that the closed loop is ``1 + L`` in the usual negative-feedback convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim.controller import Controller
from pipeline.io.ase_model import ASEModel


def policy_jacobian(controller: Controller, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(K, u0)``: Jacobian (n_cmd, n_obs) of ``controller`` at zero observation, and its output there [rad].

    ``steps`` (n_obs,) are the finite-difference steps in the observations' units.
    """
    steps = np.asarray(steps, dtype=float)
    n_obs = steps.size
    controller.reset(2 * n_obs + 1)
    probes = np.zeros((2 * n_obs + 1, n_obs))
    probes[1:n_obs + 1] = np.diag(steps)
    probes[n_obs + 1:] = -np.diag(steps)
    out = np.asarray(controller(probes), dtype=float)
    K = (out[1:n_obs + 1] - out[n_obs + 1:]).T / (2.0 * steps)
    return K, out[0]


def closed_loop_matrix(model: ASEModel, K: np.ndarray, observation_names, command_names) -> np.ndarray:
    """Discrete closed-loop matrix of ``model`` with ``u = K y`` on the state ``[x; u_prev]``."""
    io = np.atleast_1d(model.output_index(list(observation_names)))
    iu = np.atleast_1d(model.input_index(list(command_names)))
    C, D, B = model.C[io], model.D[np.ix_(io, iu)], model.Bd[:, iu]
    KC, KD = K @ C, K @ D
    top = np.hstack([model.Ad + B @ KC, B @ KD])
    bottom = np.hstack([KC, KD])
    return np.vstack([top, bottom])


@dataclass(frozen=True)
class PoleSummary:
    poles: np.ndarray        # discrete poles z (n,)
    frequency_hz: np.ndarray  # |s| / 2 pi with s = ln(z) / dt
    damping: np.ndarray       # -Re(s) / |s|

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.poles).max())

    def min_damping(self, band_hz: tuple[float, float]) -> tuple[float, float]:
        """Smallest damping ratio among oscillatory poles in ``band_hz`` and its frequency [Hz]."""
        inside = (self.frequency_hz >= band_hz[0]) & (self.frequency_hz <= band_hz[1]) & (self.poles.imag > 0)
        if not np.any(inside):
            return float("nan"), float("nan")
        i = np.argmin(np.where(inside, self.damping, np.inf))
        return float(self.damping[i]), float(self.frequency_hz[i])


def pole_summary(matrix: np.ndarray, dt: float) -> PoleSummary:
    z = np.linalg.eigvals(matrix)
    # Poles at the origin (pure sample delays) have no continuous equivalent: give them "infinite" damping.
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(z.astype(complex)) / dt
        freq = np.abs(s) / (2 * np.pi)
        damping = np.where(np.abs(s) > 0, -s.real / np.abs(s), 1.0)
    freq = np.where(np.isfinite(freq), freq, np.inf)
    damping = np.where(np.isfinite(damping), damping, 1.0)
    return PoleSummary(poles=z, frequency_hz=freq, damping=damping)


def loop_transfer(model: ASEModel, K: np.ndarray, observation_names, command_name: str,
                  freqs_hz: np.ndarray) -> np.ndarray:
    """Broken-loop response ``L = -K G`` at the flap command (n_f,), for a single-command policy ``K`` (1, n_obs)."""
    io = np.atleast_1d(model.output_index(list(observation_names)))
    iu = model.input_index(command_name)
    z = np.exp(2j * np.pi * np.asarray(freqs_hz) * model.dt)
    lam, V = np.linalg.eig(model.Ad)
    row = (K @ model.C[io]) @ V                 # (1, n)
    col = np.linalg.solve(V, model.Bd[:, iu])   # (n,)
    G = (1.0 / (z[:, None] - lam[None, :])) @ (row[0] * col)
    G = G + (K @ model.D[io, iu]).item() / z    # the sensors see the previous command (one-sample path)
    return -G


def margins(L: np.ndarray, freqs_hz: np.ndarray) -> dict[str, float]:
    """Gain and phase margins of the broken-loop response ``L`` (n_f,) on a fine grid ``freqs_hz``.

    ``gain_margin_db``: at the phase crossing (L real, negative) closest to 0 dB, ``-20 log10 |L|``; positive
    means the loop gain may grow by that much, negative that it may shrink by that much. ``phase_margin_deg``:
    the smallest phase distance ``180 - |arg L|`` of ``L`` from -1 over the gain crossings ``|L| = 1``. ``inf``
    where no crossing exists. Both describe robustness only when the nominal closed loop is stable (the stage
    reports that next to them: a policy may be stable with several crossings, Nyquist-encircling -1 properly).
    """
    mag = np.abs(L)
    result = {"gain_margin_db": float("inf"), "gain_margin_frequency_hz": float("nan"),
              "phase_margin_deg": float("inf"), "phase_margin_frequency_hz": float("nan")}
    # Phase crossings: Im(L) changes sign where Re(L) < 0; at 0 Hz and at the Nyquist frequency a discrete
    # loop is real, so a grid end that lies there counts too.
    im = L.imag
    crossings = [(i, im[i] / (im[i] - im[i + 1])) for i in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0)[0]]
    crossings += [(i, 0.0) for i in (0, len(L) - 1) if abs(im[i]) <= 1e-9 * max(abs(L[i]), 1e-300)]
    for i, t in crossings:
        j = min(i + 1, len(L) - 1)
        Lc = L[i] + t * (L[j] - L[i])
        if Lc.real < 0:
            gm = -20 * np.log10(abs(Lc.real))
            if abs(gm) < abs(result["gain_margin_db"]):
                result["gain_margin_db"] = float(gm)
                result["gain_margin_frequency_hz"] = float(freqs_hz[i] + t * (freqs_hz[j] - freqs_hz[i]))
    above = mag - 1.0
    for i in np.nonzero(np.sign(above[:-1]) * np.sign(above[1:]) < 0)[0]:
        t = above[i] / (above[i] - above[i + 1])
        Lc = L[i] + t * (L[i + 1] - L[i])
        pm = 180.0 - abs(np.degrees(np.angle(Lc)))  # phase distance of L from -1
        if pm < result["phase_margin_deg"]:
            result["phase_margin_deg"] = float(pm)
            result["phase_margin_frequency_hz"] = float(freqs_hz[i] + t * (freqs_hz[i + 1] - freqs_hz[i]))
    return result
