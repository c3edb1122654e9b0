"""Linearised closed loop: frequency responses, closed-loop poles, broken-loop transfer and margins.

Everything here is defined once and used by verification (scenario 8), the training's checkpoint selection, the
baselines' design and the comparison stage.

Sampling convention (the one of :mod:`pipeline.sim.engine`): the sensors read ``y[k] = C x[k] + D u[k-1]`` -- the
command feed-through arrives one sample late -- and a static policy acts as ``u[k] = K y[k]`` near the trim point
(``K = d pi / d y`` at ``y = 0``, central finite differences on the controller itself, so any exported form is
analysed the same way). The discrete closed loop therefore has the state ``[x; u_prev]`` (plus the controller's
own states for a dynamic controller).

Margins are loop-at-a-time at the flap commands: the loop is broken between the controller output ``i`` and the
model's flap command ``i`` with the other command loops closed, ``L(z)`` in the negative-feedback convention
(the closed loop is ``1 + L``). One convention for both margins, positive = margin:

- gain margin ``-20 log10 |L|`` at the crossing of the negative real axis nearest 0 dB (a negative value says by
  how much the loop gain may *shrink* before instability);
- phase margin ``180 deg - |arg L|`` at the unit-circle crossings, the smallest: the phase distance of ``L``
  from the critical point -1 (>= 0 by construction).

Margins measure robustness only around a stable nominal loop; whether it is stable is the closed-loop poles'
verdict (:func:`closed_loop_matrix`, :func:`pole_summary`), which every caller reports beside the margins.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit

from pipeline.io.ase_model import ASEModel, transfer_matrix
from pipeline.sim import compiled as _sim_compiled  # noqa: F401  (sets numba's cache outside the sources)
from pipeline.sim.controller import Controller

StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Discrete controller matrices ``(A, B, C, D)``: ``x[k+1] = A x + B y``, ``u = C x + D y``."""


# ---- frequency responses ------------------------------------------------------------------------------------

def discrete_frequency_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                                freqs_hz: np.ndarray, dt: float) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` at ``z = exp(j 2 pi f dt)``; shape (n_freq, n_y, n_u).

    Through :func:`pipeline.io.ase_model.transfer_matrix`: one eigen-decomposition, with a linear solve per
    frequency where ``A`` is defective (e.g. the gust-delay chain of an ASE model).
    """
    z = np.exp(2j * np.pi * np.asarray(freqs_hz, dtype=float) * dt)
    return transfer_matrix(A, B, C, D, z)


@dataclass(frozen=True)
class PlantResponses:
    """Open-loop frequency responses of a discrete plant, each (n_freq, n_out, n_in).

    ``yu``: observations <- commands, ``yw``: observations <- gust, ``eu``/``ew``: evaluation outputs
    (e.g. WRBM, flap deflections) <- commands / gust.
    """

    freqs_hz: np.ndarray
    yu: np.ndarray
    yw: np.ndarray
    eu: np.ndarray
    ew: np.ndarray


def plant_responses(model, observation_names, command_names, evaluation_names, freqs_hz) -> PlantResponses:
    """Discrete (ZOH) responses of an :class:`~pipeline.io.ase_model.ASEModel` for one actuator set.

    The responses depend on the model alone, not on any controller, yet a training evaluates the margins of
    every checkpoint on the same models: each result is kept (read-only arrays) for the lifetime of the model
    object, keyed by the names and the frequencies -- an ASE model's ``A`` is defective (the gust-delay chain),
    so each evaluation is a linear solve per frequency, ~10 s for the verification grid.
    """
    key = (tuple(observation_names), tuple(command_names), tuple(evaluation_names),
           np.asarray(freqs_hz, dtype=float).tobytes())
    cache = _model_cache(model)
    if key not in cache:
        if len(cache) >= _CACHE_ENTRIES_PER_MODEL:
            cache.pop(next(iter(cache)))
        cache[key] = _plant_responses(model, observation_names, command_names, evaluation_names, freqs_hz)
    return cache[key]


_CACHE_ENTRIES_PER_MODEL = 16
_RESPONSE_CACHES: dict[int, tuple[weakref.ref, dict]] = {}


def _model_cache(model) -> dict:
    """The response cache of ``model`` (by identity; dropped when the model is garbage-collected)."""
    entry = _RESPONSE_CACHES.get(id(model))
    if entry is None or entry[0]() is not model:
        entry = (weakref.ref(model), {})
        _RESPONSE_CACHES[id(model)] = entry
        weakref.finalize(model, _RESPONSE_CACHES.pop, id(model), None)
    return entry[1]


def _plant_responses(model, observation_names, command_names, evaluation_names, freqs_hz) -> PlantResponses:
    iu = np.atleast_1d(model.input_index(list(command_names))).astype(int)
    iw = np.atleast_1d(model.input_index(["gust_angle"])).astype(int)
    iy = np.atleast_1d(model.output_index(list(observation_names))).astype(int)
    ie = np.atleast_1d(model.output_index(list(evaluation_names))).astype(int) if len(evaluation_names) else \
        np.zeros(0, dtype=int)
    rows = np.r_[iy, ie]
    cols = np.r_[iu, iw]
    G = discrete_frequency_response(model.Ad, model.Bd[:, cols], model.C[rows], model.D[np.ix_(rows, cols)],
                                    freqs_hz, model.dt)
    ny, nu = len(iy), len(iu)
    # The sensors see the command feed-through one sample late (closed-loop simulator convention).
    z = np.exp(2j * np.pi * np.asarray(freqs_hz, dtype=float) * model.dt)
    G[:, :ny, :nu] += model.D[np.ix_(iy, iu)][None] * (1.0 / z - 1.0)[:, None, None]
    G.flags.writeable = False          # shared through the cache of plant_responses
    freqs = np.array(freqs_hz, dtype=float)
    freqs.flags.writeable = False
    return PlantResponses(freqs, G[:, :ny, :nu], G[:, :ny, nu:], G[:, ny:, :nu], G[:, ny:, nu:])


def controller_response(controller_ss, freqs_hz, dt) -> np.ndarray:
    """Frequency response of a controller's (A, B, C, D); shape (n_freq, n_cmd, n_obs)."""
    A, B, C, D = controller_ss
    return discrete_frequency_response(A, B, C, D, freqs_hz, dt)


def closed_loop_gust_response(plant: PlantResponses, K: np.ndarray) -> np.ndarray:
    """Evaluation outputs <- gust with the loop ``u = K y`` closed; shape (n_freq, n_eval, 1).

    ``T = P_ew + P_eu K (I - P_yu K)^-1 P_yw`` per frequency (exact for a linear controller).
    """
    n_y = plant.yu.shape[1]
    eye = np.eye(n_y)
    inner = np.linalg.solve(eye[None] - plant.yu @ K, plant.yw)
    return plant.ew + plant.eu @ K @ inner


def closed_loop_command_response(plant: PlantResponses, K: np.ndarray) -> np.ndarray:
    """Flap commands <- gust with the loop closed; shape (n_freq, n_cmd, 1)."""
    eye = np.eye(plant.yu.shape[1])
    return K @ np.linalg.solve(eye[None] - plant.yu @ K, plant.yw)


# ---- the linearised closed loop ------------------------------------------------------------------------------

def policy_jacobian(controller: Controller, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(K, u0)``: Jacobian (n_cmd, n_obs) of ``controller`` at zero observation, and its output there [rad].

    ``steps`` (n_obs,) are the finite-difference steps in the observations' units.
    """
    steps = np.asarray(steps, dtype=float)
    controller.reset(2 * steps.size + 1)
    return central_differences(lambda probes: np.asarray(controller(probes), dtype=float), steps)


def central_differences(f, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(J, f(0))``: the Jacobian (n_out, n_in) of the batched map ``f`` ((n, n_in) -> (n, n_out)) at the origin
    by central differences with ``steps`` (n_in,), all probes in one call."""
    steps = np.asarray(steps, dtype=float)
    n_in = steps.size
    probes = np.zeros((2 * n_in + 1, n_in))
    probes[1:n_in + 1] = np.diag(steps)
    probes[n_in + 1:] = -np.diag(steps)
    out = f(probes)
    return (out[1:n_in + 1] - out[n_in + 1:]).T / (2.0 * steps), out[0]


def linearised_controller(controller: Controller, steps: np.ndarray) -> tuple[StateSpace | np.ndarray, np.ndarray]:
    """``(controller at the origin, u0)``: the Jacobian ``K`` of :func:`policy_jacobian` for a static map, the
    discrete state space ``(A, B, C, D)`` of a controller whose linearisation has states (a SAC actor with a
    command register or filter: :meth:`~pipeline.sim.controllers.SACNumpyActor.linearisation`); ``u0`` its output at zero
    observation [rad]. ``steps`` (n_obs,): finite-difference steps in the observations' units."""
    if hasattr(controller, "linearisation") and not controller.is_static:
        return controller.linearisation(steps)
    return policy_jacobian(controller, steps)


def static_gain_state_space(K: np.ndarray) -> StateSpace:
    """A static gain ``u = K y`` (n_cmd, n_obs) as a controller without states."""
    K = np.atleast_2d(np.asarray(K, dtype=float))
    n_cmd, n_obs = K.shape
    return np.zeros((0, 0)), np.zeros((0, n_obs)), np.zeros((n_cmd, 0)), K


def closed_loop_matrix(model: ASEModel, observation_names, command_names, controller: StateSpace | np.ndarray
                       ) -> np.ndarray:
    """Discrete state matrix of ``model`` and a controller in feedback; its eigenvalues decide stability.

    ``controller``: its matrices ``(A, B, C, D)``, or a static gain ``K`` (n_cmd, n_obs). The state is
    ``[x; u_prev; x_controller]``: the plant with one delay state per command holding ``u[k-1]`` (the sensors'
    command feed-through, as in the engine), then the controller's states.
    """
    Ac, Bc, Cc, Dc = static_gain_state_space(controller) if isinstance(controller, np.ndarray) else controller
    iu = np.atleast_1d(model.input_index(list(command_names)))
    iy = np.atleast_1d(model.output_index(list(observation_names)))
    n_u = len(iu)
    A = np.block([[model.Ad, np.zeros((model.Ad.shape[0], n_u))], [np.zeros((n_u, model.Ad.shape[0] + n_u))]])
    Bu = np.vstack([model.Bd[:, iu], np.eye(n_u)])
    Cy = np.hstack([model.C[iy], model.D[np.ix_(iy, iu)]])
    n, nc = A.shape[0], Ac.shape[0]
    Acl = np.zeros((n + nc, n + nc))
    Acl[:n, :n] = A + Bu @ Dc @ Cy
    Acl[:n, n:] = Bu @ Cc
    Acl[n:, :n] = Bc @ Cy
    Acl[n:, n:] = Ac
    return Acl


def spectral_radius(A: np.ndarray) -> float:
    """Largest eigenvalue magnitude; a discrete loop is stable when it is below 1."""
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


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


def open_loop_poles(model) -> PoleSummary:
    """:func:`pole_summary` of the model's own discrete matrix ``Ad``, kept for the model's lifetime (as
    :func:`plant_responses`): every checkpoint of a training asks for the open loop's damping again."""
    cache = _model_cache(model)
    if "open_loop_poles" not in cache:
        summary = pole_summary(model.Ad, model.dt)
        for values in (summary.poles, summary.frequency_hz, summary.damping):
            values.flags.writeable = False
        cache["open_loop_poles"] = summary
    return cache["open_loop_poles"]


def mode_near(A_discrete: np.ndarray, dt: float, freq_hz: float) -> tuple[float, float]:
    """(frequency [Hz], damping ratio) of the eigenvalue of a discrete matrix nearest ``freq_hz``.

    Eigenvalues map to continuous poles ``s = log(z) / dt``; only oscillatory poles (Im s > 0) qualify.
    """
    z = np.linalg.eigvals(A_discrete).astype(complex)
    z = z[np.abs(z) > 0]  # poles at the origin (sample delays) have no continuous equivalent
    s = np.log(z) / dt
    s = s[s.imag > 1e-6]
    f = s.imag / (2 * np.pi)
    k = int(np.argmin(np.abs(f - freq_hz)))
    wn = np.abs(s[k])
    return float(np.abs(s[k]) / (2 * np.pi)), float(-s[k].real / wn)


# ---- broken loop and margins ---------------------------------------------------------------------------------

def input_loop_transfer(plant_yu: np.ndarray, controller_resp: np.ndarray, channel: int) -> np.ndarray:
    """Loop transfer broken at command ``channel`` with the other command loops closed; shape (n_freq,).

    With ``G = C P`` (positive feedback ``u = G u``), the broken-loop return is
    ``G_ii + G_io (I - G_oo)^-1 G_oi``; the negative-feedback loop transfer is its negative.
    """
    return broken_loop_transfer(controller_resp @ plant_yu, channel)


def broken_loop_transfer(G: np.ndarray, channel: int) -> np.ndarray:
    """:func:`input_loop_transfer` from the loop ``G = C P`` (n_freq, n_cmd, n_cmd) itself (one product for all
    the channels of a loop)."""
    others = [j for j in range(G.shape[1]) if j != channel]
    g_ii = G[:, channel, channel]
    if others:
        G_oo = G[:, others][:, :, others]
        G_oi = G[:, others, channel][:, :, None]
        G_io = G[:, channel, others][:, None, :]
        eye = np.eye(len(others))
        g_ii = g_ii + (G_io @ np.linalg.solve(eye[None] - G_oo, G_oi))[:, 0, 0]
    return -g_ii


def loop_transfer(model: ASEModel, K: np.ndarray, observation_names, command_name: str,
                  freqs_hz: np.ndarray) -> np.ndarray:
    """Broken-loop response ``L = -K G`` at the flap command (n_f,), for a single-command policy ``K`` (1, n_obs)."""
    plant = plant_responses(model, observation_names, [command_name], (), freqs_hz)
    K = np.atleast_2d(np.asarray(K, dtype=float))
    return input_loop_transfer(plant.yu, np.broadcast_to(K, (len(plant.freqs_hz),) + K.shape), 0)


@dataclass(frozen=True)
class Margins:
    """Gain and phase margin of a loop transfer (module docstring: positive = margin); ``inf`` where the loop
    never crosses the respective line, and then the frequency is ``nan``."""

    gain_margin_db: float
    gain_margin_freq_hz: float
    phase_margin_deg: float
    phase_margin_freq_hz: float

    def as_dict(self) -> dict:
        """For JSON: non-finite values as None."""
        return {k: (None if not np.isfinite(v) else float(v)) for k, v in self.__dict__.items()}


def stability_margins(freqs_hz: np.ndarray, L: np.ndarray) -> Margins:
    """Gain and phase margins of the broken-loop response ``L`` (n_f,) on a fine grid ``freqs_hz``.

    ``gain_margin_db``: at the phase crossing (L real, negative) closest to 0 dB, ``-20 log10 |L|``; positive
    means the loop gain may grow by that much, negative that it may shrink by that much. ``phase_margin_deg``:
    the smallest phase distance ``180 - |arg L|`` of ``L`` from -1 over the gain crossings ``|L| = 1``. ``inf``
    where no crossing exists. Both describe robustness only when the nominal closed loop is stable (the stage
    reports that next to them: a policy may be stable with several crossings, Nyquist-encircling -1 properly).

    Kept beside ``control.stability_margins`` (same margins within 1e-5 dB / 1e-5 deg on a 20 000-point grid,
    test): the loop here is samples of a MIMO loop broken at one input with the others closed
    (:func:`input_loop_transfer`, ~250-state plants), which python-control takes as an LTI object (its polynomial
    method is ill-conditioned there and falls back) or as FRD samples it spline-fits -- 0.06 ms here against 270 ms
    for 3 000 points (measured), called per channel, airspeed and checkpoint; this also keeps the grid-end
    crossings (0 Hz, Nyquist), the unsigned phase margin and the committed margins' bits.
    """
    L = np.asarray(L)
    freqs_hz = np.asarray(freqs_hz, dtype=float)
    mag = np.abs(L)
    result = {"gain_margin_db": float("inf"), "gain_margin_freq_hz": float("nan"),
              "phase_margin_deg": float("inf"), "phase_margin_freq_hz": float("nan")}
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
                result["gain_margin_freq_hz"] = float(freqs_hz[i] + t * (freqs_hz[j] - freqs_hz[i]))
    above = mag - 1.0
    for i in np.nonzero(np.sign(above[:-1]) * np.sign(above[1:]) < 0)[0]:
        t = above[i] / (above[i] - above[i + 1])
        Lc = L[i] + t * (L[i + 1] - L[i])
        pm = 180.0 - abs(np.degrees(np.angle(Lc)))  # phase distance of L from -1
        if pm < result["phase_margin_deg"]:
            result["phase_margin_deg"] = float(pm)
            result["phase_margin_freq_hz"] = float(freqs_hz[i] + t * (freqs_hz[i + 1] - freqs_hz[i]))
    return Margins(**result)


# ---- disk margins and the whole-loop analysis -------------------------------------------------------------------

def input_sensitivity(plant_yu: np.ndarray, controller_resp: np.ndarray) -> np.ndarray:
    """Sensitivity at the plant input ``S = (I - K P)^-1`` (the loop ``u = K y``, ``y = P u``, positive feedback
    as in :func:`input_loop_transfer`; ``I + L`` with ``L = -K P`` in the negative-feedback convention); shape
    (n_freq, n_cmd, n_cmd). ``plant_yu`` (n_freq, n_obs, n_cmd), ``controller_resp`` (n_freq, n_cmd, n_obs)."""
    return sensitivity_of_loop(controller_resp @ plant_yu)


def sensitivity_of_loop(G: np.ndarray) -> np.ndarray:
    """:func:`input_sensitivity` from the loop ``G = C P`` (n_freq, n_cmd, n_cmd) itself."""
    eye = np.eye(G.shape[1])
    return np.linalg.inv(eye[None] - G)


@dataclass(frozen=True)
class DiskMargin:
    """Symmetric (skew 0) disk margin of a loop at the plant input.

    ``alpha``: the largest disk size for which every simultaneous complex gain/phase variation
    ``(1 + delta/2) / (1 - delta/2)``, ``|delta| < alpha``, of the command channels keeps the loop stable; for one
    channel ``alpha = 1 / max_f |S - 1/2|`` exactly (Seiler, Packard and Gahinet 2020), for several channels
    ``1 / max_f sigma_max(S - I/2)`` -- a full complex block, which is a lower bound of the margin against
    independent per-channel variations (so conservative, never optimistic). ``gain_margin_db`` = 20 log10
    ((1 + alpha/2) / (1 - alpha/2)) (inf for alpha >= 2) and ``phase_margin_deg`` = 2 atan(alpha/2): the gain and
    phase variations the disk guarantees, each alone. ``frequency_hz``: where the disk is smallest.
    ``sensitivity_peak_db``: 20 log10 max_f sigma_max(S), the peak of the input sensitivity.
    """

    alpha: float
    gain_margin_db: float
    phase_margin_deg: float
    frequency_hz: float
    sensitivity_peak_db: float


_BOUND_SLACK = 1e-9
"""Relative slack of the singular-value bounds in :func:`largest_singular_value_peak` (both sides are exact to a
few ulp, ~1e-15: the slack only has to cover that)."""


def largest_singular_value_peak(M: np.ndarray) -> tuple[int, float]:
    """``(i, sigma)``: the first index ``i`` of the largest ``sigma_max(M[i])`` over a stack ``M`` (n, p, q) and
    that value -- bit for bit ``np.linalg.svd(M, compute_uv=False)[:, 0]``'s argmax and max, for a fraction of
    its cost. The SVD is taken only where the peak can be, from bounds of the largest eigenvalue ``lambda`` of
    ``A = M^H M`` (``sigma_max^2``): from below, the Rayleigh quotient of each column of ``A``,
    ``(A^3)_jj / (A^2)_jj <= lambda``; from above, with ``c = trace(A) / q``, ``lambda - c <= max_i |lambda_i - c|
    <= ||(A - c I)^2||_F^(1/2)`` -- within the spread of the eigenvalues, so tight also where they are nearly
    equal (an input sensitivity near the identity). A matrix whose upper bound is below the largest lower bound of
    the stack cannot hold the maximum. (LAPACK's SVD of a matrix does not depend on the others in the stack, so
    the values taken are those of the whole stack's SVD.) Where ``A``'s eigenvalues lie close together these
    bounds are loose (a four-flap loop's shifted sensitivity: ~3 000 of 20 000 frequencies left), so the
    matrices they leave get tighter ones first (:func:`_refined_sigma_squared_bounds`: a few left, for ~3 ms
    instead of ~12 ms of SVD; issue 24)."""
    M = np.asarray(M)
    scaled = np.ascontiguousarray(M / max(float(np.abs(M).max()), np.finfo(float).tiny),   # bounds near 1: no
                                  dtype=np.complex128)                                     # over- or underflow
    upper, lower = _sigma_squared_bounds(scaled)
    candidates = np.flatnonzero(upper >= lower.max() * (1.0 - _BOUND_SLACK))
    if len(candidates) > 1:
        refined_upper, refined_lower = _refined_sigma_squared_bounds(scaled[candidates])
        best_lower = max(lower.max(), refined_lower.max())
        candidates = candidates[np.minimum(upper[candidates], refined_upper) >= best_lower * (1.0 - _BOUND_SLACK)]
    sigma = np.linalg.svd(M[candidates], compute_uv=False)[:, 0]
    k = int(np.argmax(sigma))
    return int(candidates[k]), float(sigma[k])


@njit(cache=True, inline="always")
def _gram(M, f, A):
    """``A = M[f]^H M[f]`` (q x q) in place; returns ``trace(A) / q``, the mean of its eigenvalues."""
    p, q = M.shape[1], M.shape[2]
    for i in range(q):
        for j in range(q):
            acc = 0j
            for k in range(p):
                acc += M[f, k, i].conjugate() * M[f, k, j]
            A[i, j] = acc
    c = 0.0
    for i in range(q):
        c += A[i, i].real
    return c / q


@njit(cache=True)
def _sigma_squared_bounds(M):
    """Per matrix of the stack ``M`` (n, p, q) complex: ``(upper, lower)`` (n,) bounds of ``sigma_max^2``, the
    largest eigenvalue of ``A = M^H M`` -- ``c + ||(A - c I)^2||_F^(1/2)`` with ``c = trace(A) / q`` and the
    largest column Rayleigh quotient ``(A^3)_jj / (A^2)_jj`` (0 where ``(A^2)_jj`` is 0); see
    :func:`largest_singular_value_peak`. Compiled because NumPy spends ~25 ms per 20 000 4x4 matrices on a
    dozen stacked products and reductions here, ten times per checkpoint gate of a four-flap policy (issue 24),
    and only the candidates' SVD, not these bounds, makes the result's bits."""
    n, p, q = M.shape
    upper, lower = np.empty(n), np.empty(n)
    A = np.empty((q, q), np.complex128)
    B = np.empty((q, q), np.complex128)
    A2 = np.empty((q, q), np.complex128)
    for f in range(n):
        c = _gram(M, f, A)
        for i in range(q):
            for j in range(q):
                B[i, j] = A[i, j] - c if i == j else A[i, j]
        frobenius = 0.0
        for i in range(q):
            for j in range(q):
                bb, aa = 0j, 0j
                for k in range(q):
                    bb += B[i, k] * B[k, j]
                    aa += A[i, k] * A[k, j]
                frobenius += bb.real * bb.real + bb.imag * bb.imag
                A2[i, j] = aa
        upper[f] = c + math.sqrt(math.sqrt(frobenius))
        best = 0.0
        for i in range(q):
            a2 = A2[i, i].real
            if a2 > 0:
                a3 = 0.0
                for j in range(q):
                    a3 += (A2[i, j] * A[j, i]).real
                best = max(best, a3 / a2)
        lower[f] = best
    return upper, lower


POWER_SQUARINGS = 3
"""Squarings of the shifted matrices in :func:`_refined_sigma_squared_bounds`: their eighth powers."""


@njit(cache=True, inline="always")
def _product(X, Y, out):
    """``out = X Y`` for square complex matrices (``out`` distinct from both)."""
    q = X.shape[0]
    for i in range(q):
        for j in range(q):
            acc = 0j
            for k in range(q):
                acc += X[i, k] * Y[k, j]
            out[i, j] = acc


@njit(cache=True, inline="always")
def _shifted_power(A, shift, X, Y):
    """``(A - shift I)^m`` with ``m = 2^POWER_SQUARINGS``, by repeated squaring in the scratch ``X``, ``Y``;
    returns the one that holds it."""
    q = A.shape[0]
    for i in range(q):
        for j in range(q):
            X[i, j] = A[i, j] - shift if i == j else A[i, j]
    for _ in range(POWER_SQUARINGS):
        _product(X, X, Y)
        X, Y = Y, X
    return X


@njit(cache=True)
def _refined_sigma_squared_bounds(M):
    """Tighter ``(upper, lower)`` (n,) bounds of ``sigma_max^2`` than :func:`_sigma_squared_bounds`'s, for the
    matrices those leave (about four times their cost per matrix).

    With ``A = M^H M``, ``c = trace(A) / q``, ``B = A - c I`` and ``m = 2^POWER_SQUARINGS``: ``spread =
    ||B^m||_F^(1/m) >= max_i |lambda_i - c|``, so ``P = A - (c - spread) I`` is positive semi-definite, with
    ``A``'s eigenvectors and ``lambda_max``'s eigenvalue the largest. Upper: the smaller of ``c + spread`` (tight
    where ``lambda_max`` is the eigenvalue farthest from ``c``) and ``c - spread + trace(P^m)^(1/m)`` (tight
    also where a small eigenvalue lies farther). Lower: the largest Rayleigh quotient of ``A`` at the columns
    of ``P^m``, ``m`` power steps towards ``lambda_max``'s eigenvector. On a four-flap loop's shifted sensitivity
    (``lambda_i`` = 0.89, 0.92, 0.93, 1.13, where the first pass's lower bound is 1.02) both lie within ~5e-8 of
    ``lambda``, and one or two of ~3 000 frequencies are left."""
    n, p, q = M.shape
    upper, lower = np.empty(n), np.empty(n)
    A = np.empty((q, q), np.complex128)
    X = np.empty((q, q), np.complex128)
    Y = np.empty((q, q), np.complex128)
    AP = np.empty((q, q), np.complex128)
    for f in range(n):
        c = _gram(M, f, A)
        power = _shifted_power(A, c, X, Y)
        frobenius = 0.0
        for i in range(q):
            for j in range(q):
                frobenius += power[i, j].real * power[i, j].real + power[i, j].imag * power[i, j].imag
        spread = frobenius ** (0.5 / 2 ** POWER_SQUARINGS)
        power = _shifted_power(A, c - spread, X, Y)
        trace = 0.0
        for i in range(q):
            trace += power[i, i].real
        upper[f] = min(c + spread, c - spread + max(trace, 0.0) ** (1.0 / 2 ** POWER_SQUARINGS))
        _product(A, power, AP)
        best = 0.0
        for j in range(q):
            norm, quotient = 0.0, 0.0
            for i in range(q):
                norm += power[i, j].real * power[i, j].real + power[i, j].imag * power[i, j].imag
                quotient += (power[i, j].conjugate() * AP[i, j]).real
            if norm > 0:
                best = max(best, quotient / norm)
        lower[f] = best
    return upper, lower


def disk_margin(freqs_hz: np.ndarray, sensitivity: np.ndarray) -> DiskMargin:
    """:class:`DiskMargin` from the input sensitivity (n_freq, n_cmd, n_cmd) on a fine frequency grid; meaningful
    only for a stable nominal loop (the caller checks that)."""
    n = sensitivity.shape[1]
    shifted = sensitivity - 0.5 * np.eye(n)[None]
    i, peak = largest_singular_value_peak(shifted)
    alpha = float(1.0 / peak)
    half = 0.5 * alpha
    gm = float("inf") if half >= 1.0 else float(20 * np.log10((1 + half) / (1 - half)))
    s_peak = float(20 * np.log10(largest_singular_value_peak(sensitivity)[1]))
    return DiskMargin(alpha=alpha, gain_margin_db=gm, phase_margin_deg=float(np.degrees(2 * np.arctan(half))),
                      frequency_hz=float(np.asarray(freqs_hz)[i]), sensitivity_peak_db=s_peak)


@dataclass(frozen=True)
class LoopAnalysis:
    """Everything the deployment checks read of one closed loop (one controller, one plant, one airspeed).

    ``spectral_radius`` and ``stable`` from the closed-loop poles; ``largest_pole_frequency_hz`` the oscillation
    frequency ``arg(z) / (2 pi dt)`` of the least stable pole (what a limit cycle grown from it oscillates at); ``min_damping`` / ``min_damping_frequency_hz``
    in ``damping_band_hz``. Margins exist only for a stable loop (None otherwise: a margin around an unstable loop
    is not a margin): loop-at-a-time gain and phase margins at each command channel (the worst over the
    channels), the symmetric disk margin of all channels together and the input sensitivity peak.
    """

    spectral_radius: float
    stable: bool
    largest_pole_frequency_hz: float
    min_damping: float
    min_damping_frequency_hz: float
    margins_by_channel: dict | None
    gain_margin_db: float | None
    gain_margin_frequency_hz: float | None
    phase_margin_deg: float | None
    phase_margin_frequency_hz: float | None
    disk: DiskMargin | None
    loop_transfer: np.ndarray | None     # (n_freq, n_cmd) broken-loop response per channel; None if unstable
    poles: PoleSummary                   # the closed-loop poles the verdict was read from


def analyse_loop(model, observation_names, command_names, controller: StateSpace | np.ndarray,
                 freqs_hz: np.ndarray, damping_band_hz: tuple[float, float] = (1.0, 60.0)) -> LoopAnalysis:
    """:class:`LoopAnalysis` of ``controller`` (its matrices or a static gain) on ``model`` -- an ASE model or the
    implementation loop of :func:`pipeline.sim.implementation_loop.implementation_loop_model`."""
    Ac, Bc, Cc, Dc = static_gain_state_space(controller) if isinstance(controller, np.ndarray) else controller
    ss = (Ac, Bc, Cc, Dc)
    poles = pole_summary(closed_loop_matrix(model, observation_names, command_names, ss), model.dt)
    rho = poles.spectral_radius
    stable = bool(rho < 1.0)
    # the oscillation frequency of the least stable pole, arg(z) / (2 pi dt): what a limit cycle that grows from
    # it oscillates at (|s| / 2 pi would include its growth rate)
    largest = float(abs(np.angle(poles.poles[int(np.argmax(np.abs(poles.poles)))])) / (2 * np.pi * model.dt))
    zeta, f_zeta = poles.min_damping(damping_band_hz)
    if not stable:
        return LoopAnalysis(rho, False, largest, zeta, f_zeta, None, None, None, None, None, None, None, poles)
    plant = plant_responses(model, observation_names, command_names, (), freqs_hz)
    K = controller_response(ss, plant.freqs_hz, model.dt)
    by_channel, loops = {}, []
    G = K @ plant.yu    # the loop C P (n_freq, n_cmd, n_cmd), once for every channel and the sensitivity
    for j, name in enumerate(command_names):
        L = broken_loop_transfer(G, j)
        loops.append(L)
        by_channel[name] = stability_margins(plant.freqs_hz, L)
    gm_channel = min(by_channel, key=lambda c: abs(by_channel[c].gain_margin_db))
    pm_channel = min(by_channel, key=lambda c: by_channel[c].phase_margin_deg)
    finite = lambda v: None if not np.isfinite(v) else float(v)  # noqa: E731
    gm, pm = by_channel[gm_channel], by_channel[pm_channel]
    disk = disk_margin(plant.freqs_hz, sensitivity_of_loop(G))
    return LoopAnalysis(rho, True, largest, zeta, f_zeta, {c: m.as_dict() for c, m in by_channel.items()},
                        float(gm.gain_margin_db), finite(gm.gain_margin_freq_hz), float(pm.phase_margin_deg),
                        finite(pm.phase_margin_freq_hz), disk, np.stack(loops, axis=1), poles)
