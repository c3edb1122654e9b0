"""The virtual wind tunnel's "truth" plant: honest model-form differences from the training model.

A synthetic campaign is only useful if the tunnel is *not* the model the controller was trained on. Three kinds
of difference are applied, each configured and recorded in the campaign file:

1. **Structure** (:func:`perturb_structure`): every structural mode gets its stiffness scaled and its damping
   ratio raised, directly in the assembled ASE model. With mass-normalised modes (``Mff = I``,
   ``Kff = diag(omega^2)``, ``Bff = diag(2 zeta omega)``) a change ``dK = (s - 1) omega^2``,
   ``dB = 2 d_zeta omega`` of mode ``i`` enters the modal acceleration equation as
   ``dA[qd_i, q_i] = -dK``, ``dA[qd_i, qd_i] = -dB``. Two approximations, both first order in the change and
   documented in ``docs/windtunnel.md``: the air's apparent mass is not re-inverted (it is small against the
   structural modal mass), and outputs that depend on the modal accelerations are updated through a gain matrix
   ``dy/dqdd`` -- exact for the modal-acceleration and accelerometer outputs (``acc = T qdd``, found by least
   squares and checked); for the root loads the stage supplies the inertial force-summation gain
   ``-Rwr Mgg PHIgf`` from the raw matrices (Eq. 15: the external loads of a given state are unchanged, the
   inertial ones follow the new accelerations; the aerodynamic apparent-mass share is neglected). Without raw
   matrices the loads keep the nominal state-to-load map.
2. **Gust field** (:func:`spanwise_gust_factor`, :func:`generator_amplitude`): the model has one uniform gust
   input, but the generators' field weakens towards the wing tip and with excitation frequency. The spanwise
   profile ``s(eta)`` is folded into one factor on the model's gust input column, weighted with the first
   bending mode shape (the mode that carries the WRBM near resonance): a generalised-force equivalence for that
   mode. The gust probe keeps measuring the reference (uncorrected) angle, as a probe upstream of the wing does.
   The generator amplitude falls as a power law in frequency, calibrated at the reference frequency.
3. **Run-to-run scatter and data acquisition** are applied per run by :mod:`pipeline.windtunnel.virtual`.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from pipeline.io.ase_model import ASEModel, discretise_zoh

_MODE_STATE = re.compile(r"^q(\d+)$")


def structural_mode_states(model: ASEModel) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the modal displacement states ``q01..`` and their velocities ``qd01..``, each (n_modes,)."""
    numbers = [m.group(1) for s in model.states if (m := _MODE_STATE.match(s))]
    if not numbers:
        raise ValueError("model has no structural states named q01, q02, ...")
    iq = np.array([model.states.index(f"q{n}") for n in numbers])
    iqd = np.array([model.states.index(f"qd{n}") for n in numbers])
    return iq, iqd


def accelerometer_qdd_gain(model: ASEModel, tol: float = 1e-8) -> np.ndarray:
    """Gain ``dy/dqdd`` (n_out, n_modes) of the outputs that are linear maps of the modal accelerations.

    Rows: 1 for the modal-acceleration outputs ``qddNN``; the least-squares ``T`` of ``acc = T qdd`` for each
    accelerometer whose row of ``[C D]`` it reproduces to ``tol`` (relative); 0 for every other output.
    """
    iq, _ = structural_mode_states(model)
    numbers = [model.states[i][1:] for i in iq]
    iqdd = np.array([model.outputs.index(f"qdd{n}") for n in numbers])
    basis = np.hstack([model.C[iqdd], model.D[iqdd]])  # (n_modes, n_x + n_u)
    gain = np.zeros((len(model.outputs), len(iq)))
    gain[iqdd, np.arange(len(iq))] = 1.0
    for k, name in enumerate(model.outputs):
        if not name.startswith("acc_"):
            continue
        coeffs = _combination_of_rows(basis, np.concatenate([model.C[k], model.D[k]]), tol)
        if coeffs is not None:
            gain[k] = coeffs
    return gain


def _combination_of_rows(basis: np.ndarray, row: np.ndarray, tol: float) -> np.ndarray | None:
    """Least-squares coefficients ``c`` with ``c @ basis = row``, or None when that misses ``row`` by more than
    ``tol`` (relative). ``basis`` (n_basis, n), ``row`` (n,)."""
    coeffs, *_ = np.linalg.lstsq(basis.T, row, rcond=None)
    if np.linalg.norm(coeffs @ basis - row) <= tol * max(np.linalg.norm(row), 1e-300):
        return coeffs
    return None


def filter_input_qdd_gain(model: ASEModel, tol: float = 1e-8) -> np.ndarray:
    """Gain (n_states, n_modes) of the sensor-filter state derivatives on the modal accelerations.

    A filter state whose derivative is ``Af xf + b acc`` with ``acc = T qdd`` has the row ``b T`` here (found by
    least squares on the rows of ``[A B]`` outside the filter states, as in :func:`accelerometer_qdd_gain`);
    every other state has a zero row. Models without sensor filters give all zeros.
    """
    from pipeline.model.sensors import SENSOR_FILTER_GROUP

    iq, iqd = structural_mode_states(model)
    gain = np.zeros((model.n_states, len(iq)))
    groups = np.asarray(model.state_groups)
    filtered = groups == SENSOR_FILTER_GROUP
    if not filtered.any():
        return gain
    other = ~filtered
    basis = np.hstack([model.A[np.ix_(iqd, other)], model.B[iqd]])  # (n_modes, n_other + n_u)
    for r in np.flatnonzero(filtered):
        coeffs = _combination_of_rows(basis, np.concatenate([model.A[r, other], model.B[r]]), tol)
        if coeffs is None:
            raise ValueError(f"sensor-filter state {model.states[r]} is not driven by the modal accelerations")
        gain[r] = coeffs
    return gain


def wind_off_mode_frequencies(model: ASEModel) -> np.ndarray:
    """Fallback estimate of the structural circular frequencies [rad/s] from the model's own diagonal.

    ``sqrt(-A[qd_i, q_i])`` includes the aerodynamic stiffness at the model's airspeed; use the raw ``Kff``
    when it is available.
    """
    iq, iqd = structural_mode_states(model)
    return np.sqrt(np.clip(-model.A[iqd, iq], 0.0, None))


def perturb_structure(model: ASEModel, stiffness_scale: float | np.ndarray, damping_ratio_add: float | np.ndarray,
                      omega: np.ndarray, qdd_output_gain: np.ndarray | None = None) -> ASEModel:
    """The model with modal stiffness ``omega^2`` scaled by ``stiffness_scale`` and damping ratios raised.

    Parameters
    ----------
    stiffness_scale : scalar or (n_modes,), factor on the modal stiffness (1.04 -> frequencies about +2 %).
    damping_ratio_add : scalar or (n_modes,), added modal damping ratio (0.005 = +0.5 % critical).
    omega : (n_modes,) wind-off circular frequencies [rad/s] (``sqrt(diag(Kff))``).
    qdd_output_gain : (n_out, n_modes) ``dy/dqdd``; default :func:`accelerometer_qdd_gain`.
    The discrete matrices are recomputed by ZOH at the model's ``dt``.
    """
    iq, iqd = structural_mode_states(model)
    omega = np.asarray(omega, dtype=float)
    if omega.shape != iq.shape:
        raise ValueError(f"omega has {omega.size} entries for {iq.size} structural modes")
    d_stiffness = (np.broadcast_to(stiffness_scale, omega.shape) - 1.0) * omega**2
    d_damping = 2.0 * np.broadcast_to(damping_ratio_add, omega.shape) * omega
    dA_rows = np.zeros((iq.size, model.n_states))  # change of the modal-acceleration rows of A
    dA_rows[np.arange(iq.size), iq] = -d_stiffness
    dA_rows[np.arange(iq.size), iqd] = -d_damping
    A = model.A.copy()
    A[iqd] += dA_rows
    # State rows driven by the modal accelerations change with them: the input rows of the accelerometers'
    # anti-aliasing filters (pipeline.model.sensors), whose input is the unfiltered acceleration T qdd.
    A += filter_input_qdd_gain(model) @ dA_rows
    gain = accelerometer_qdd_gain(model) if qdd_output_gain is None else qdd_output_gain
    C = model.C + gain @ dA_rows
    Ad, Bd = discretise_zoh(A, model.B, model.dt)
    return replace(model, A=A, C=C, Ad=Ad, Bd=Bd)


def scale_gust_input(model: ASEModel, factor: float) -> ASEModel:
    """The model with its gust input column (B, Bd and D) multiplied by ``factor``."""
    j = model.input_index("gust_angle")
    B, Bd, D = model.B.copy(), model.Bd.copy(), model.D.copy()
    B[:, j] *= factor
    Bd[:, j] *= factor
    D[:, j] *= factor
    return replace(model, B=B, Bd=Bd, D=D)


def cantilever_first_bending_shape(eta: np.ndarray) -> np.ndarray:
    """First bending mode of a uniform clamped-free beam at relative span ``eta`` in [0, 1], tip value 1."""
    beta = 1.8751040687119611
    sigma = (np.cosh(beta) + np.cos(beta)) / (np.sinh(beta) + np.sin(beta))
    x = beta * np.asarray(eta, dtype=float)
    shape = np.cosh(x) - np.cos(x) - sigma * (np.sinh(x) - np.sin(x))
    return shape / (np.cosh(beta) - np.cos(beta) - sigma * (np.sinh(beta) - np.sin(beta)))


def spanwise_gust_factor(tip_ratio: float, exponent: float = 2.0, n_points: int = 201) -> float:
    """Effective uniform-gust factor of the profile ``s(eta) = 1 - (1 - tip_ratio) eta^exponent``.

    The weight is the first bending mode shape, the generalised-force equivalence for that mode:
    ``kappa = int s(eta) phi_1(eta) d eta / int phi_1(eta) d eta``. ``tip_ratio = 1`` gives 1 (uniform gust).
    """
    eta = np.linspace(0.0, 1.0, n_points)
    phi = cantilever_first_bending_shape(eta)
    profile = 1.0 - (1.0 - tip_ratio) * eta**exponent
    return float(np.trapezoid(profile * phi, eta) / np.trapezoid(phi, eta))


def generator_amplitude(reference_amplitude: float, frequency_hz: float | np.ndarray, reference_hz: float,
                        exponent: float) -> float | np.ndarray:
    """Gust-angle amplitude of the generators at ``frequency_hz``: ``a_ref (f_ref / f)^exponent``.

    The generators are calibrated at ``reference_hz`` (the same amplitude as the simulation there); the vanes'
    output falls with frequency for ``exponent > 0``.
    """
    return reference_amplitude * (reference_hz / np.asarray(frequency_hz, dtype=float)) ** exponent
