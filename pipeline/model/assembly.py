"""From raw matrices to the linear aeroservoelastic state space (paper Eqs. 1-15).

Steps:

1. :func:`generalised_aero_forces` -- tabulated forces on the modes and on the root balance for modal motion,
   flap rotation and gust: ``Q_x(k) = E Qjj(k) W_x(k)`` with ``E = [PHIgf^T; Rwr] Tkg^T Skj`` and the downwash
   ``W_f = (D1jg + i k D2jg) PHIgf``, ``W_c = D1jc + i k D2jc``, ``W_G = exp(-i k x_j / b)``.
2. :func:`fit_aerodynamics` -- Roger RFA for modes (A0, A1, A2, lags) and flaps (A0, A1, lags: a first-order
   actuator provides the flap rate but not its acceleration), Pade-chain + lag fit for the gust.
3. :func:`ase_state_space` -- at one airspeed: states
   ``[q, q', modal lags (n_lag x n_f), flap lags (n_lag x 4), gust delay chain, gust lags, actuators]``,
   inputs ``[gust_angle, flap1_cmd .. flap4_cmd]``, outputs ``[q, q', q'', acc_1a .. acc_5b, Fx .. Mz,
   flap1 .. flap4]``. Root loads by force summation (Eq. 15): aerodynamic loads minus ``Rwr Mgg PHIgf q''``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.io.errors import ConfigError
from pipeline.io.ase_model import ASEModel, FLAP_NAMES, ROOT_LOAD_NAMES, SENSOR_NAMES, discretise_zoh
from pipeline.io.raw_matrices import RawMatrices
from pipeline.model.sensors import SensorFilter, append_output_filters
from pipeline.model.rfa import (GustRFA, RogerRFA, fit_gust_rfa, fit_roger_rfa, pade_delay_coefficients,
                                relative_error_per_column, relative_error_per_k)


@dataclass(frozen=True)
class GeneralisedAeroForces:
    """Tabulated forces per unit dynamic pressure. Rows: n_f modal forces then 6 root loads.

    ``modes`` (n_k, n_f + 6, n_f), ``flaps`` (n_k, n_f + 6, 4), ``gust`` (n_k, n_f + 6) [per rad of gust angle];
    ``gust_groups`` (n_k, n_f + 6, n_groups): the gust column of each panel group (their sum is ``gust``), whose
    mean penetration delay is ``group_delays`` (semi-chords).
    """

    k: np.ndarray
    modes: np.ndarray
    flaps: np.ndarray
    gust: np.ndarray
    gust_groups: np.ndarray
    group_delays: np.ndarray
    semi_chord: float


def gust_panel_groups(x_rel_b: np.ndarray, n_groups: int) -> tuple[np.ndarray, np.ndarray]:
    """Split panels into ``n_groups`` equal ranges of x; returns (group of each panel, mean delay of each group).
    Positions ``x_rel_b`` are in semi-chords from the most upstream control point."""
    edges = np.linspace(0.0, x_rel_b.max(), n_groups + 1)
    group = np.clip(np.searchsorted(edges, x_rel_b, side="right") - 1, 0, n_groups - 1)
    delays = np.array([x_rel_b[group == g].mean() if np.any(group == g) else 0.5 * (edges[g] + edges[g + 1])
                       for g in range(n_groups)])
    return group, delays


def generalised_aero_forces(raw: RawMatrices, gust_groups: int = 4) -> GeneralisedAeroForces:
    k = raw["kred"]
    b = 0.5 * float(raw["cref"])
    PHI = raw["PHIgf"]
    force_to_g = raw["Tkg"].T @ raw["Skj"]                   # (g, j)
    E = np.vstack([PHI.T @ force_to_g, raw["Rwr"] @ force_to_g])  # (f + 6, j)
    Wf1, Wf2 = raw["D1jg"] @ PHI, raw["D2jg"] @ PHI
    x = raw["xj"]
    x_rel_b = (x - x.min()) / b  # the gust reaches the most upstream control point at t = 0
    group, delays = gust_panel_groups(x_rel_b, gust_groups)
    onehot = np.eye(len(delays))[group]  # (j, n_groups)
    modes, flaps, grouped = [], [], []
    for i, kk in enumerate(k):
        EQ = E @ raw["Qjj"][i]
        modes.append(EQ @ (Wf1 + 1j * kk * Wf2))
        flaps.append(EQ @ (raw["D1jc"] + 1j * kk * raw["D2jc"]))
        grouped.append(EQ @ (onehot * np.exp(-1j * kk * x_rel_b)[:, None]))
    grouped = np.array(grouped)
    return GeneralisedAeroForces(k, np.array(modes), np.array(flaps), grouped.sum(axis=2), grouped, delays, b)


@dataclass(frozen=True)
class AeroFit:
    modes: RogerRFA
    flaps: RogerRFA
    gust: GustRFA
    errors: dict  # per-column and per-k relative errors


def fit_aerodynamics(gaf: GeneralisedAeroForces, lag_poles: np.ndarray, gust_lag_poles: np.ndarray,
                     gust_delay_tolerance: float = 0.01) -> AeroFit:
    modes = fit_roger_rfa(gaf.k, gaf.modes, lag_poles, velocity=True, acceleration=True)
    flaps = fit_roger_rfa(gaf.k, gaf.flaps, lag_poles, velocity=True, acceleration=False)
    gust = fit_gust_rfa(gaf.k, gaf.gust_groups, gaf.group_delays, gust_lag_poles, gust_delay_tolerance)
    fits = {"modes": (gaf.modes, modes.evaluate(gaf.k)), "flaps": (gaf.flaps, flaps.evaluate(gaf.k)),
            "gust": (gaf.gust[:, :, None], gust.evaluate(gaf.k)[:, :, None])}
    errors = {
        name: {"per_column": relative_error_per_column(Q, Qf).tolist(), "per_k": relative_error_per_k(Q, Qf).tolist()}
        for name, (Q, Qf) in fits.items()
    }
    errors["max_rel_error"] = float(max(max(e["per_column"]) for e in errors.values() if isinstance(e, dict)))
    return AeroFit(modes, flaps, gust, errors)


def ase_state_space(raw: RawMatrices, fit: AeroFit, airspeed: float, air_density: float,
                    actuator_time_constant: float, dt: float,
                    sensor_filter: SensorFilter | None = None) -> ASEModel:
    """The continuous and ZOH-discrete ASE model at one airspeed; with ``sensor_filter`` every ``acc_*``
    output is the accelerometer signal after its analogue anti-aliasing low-pass (:mod:`pipeline.model.sensors`)."""
    delays = np.asarray(fit.gust.group_delays, dtype=float)
    if np.any(delays <= 0.0):
        # a group of only the most upstream control points (an unswept leading edge, few chordwise panels) has no
        # penetration delay: its Pade "delay" would be a state without dynamics, a pole at 0 that the later
        # analyses (balanced reduction, margins) cannot take
        raise ConfigError("model.rfa.gust_groups", "gust_groups",
                          "groups that each reach behind the most upstream control points (fewer groups for this "
                          "panelling: every group needs a mean penetration delay > 0)",
                          f"{len(delays)} groups, mean delays {np.round(delays, 3).tolist()} semi-chords")
    parts = _continuous_ase(raw, fit, airspeed, air_density, actuator_time_constant)
    if sensor_filter is not None:
        accelerometers = [name for name in parts["outputs"] if name.startswith("acc_")]
        parts = append_output_filters(parts, accelerometers, sensor_filter)
        parts["attrs"] = {**parts["attrs"], "sensor_filter_order": sensor_filter.order,
                          "sensor_filter_cutoff_hz": float(sensor_filter.cutoff_hz)}
    Ad, Bd = discretise_zoh(parts["A"], parts["B"], dt)
    return ASEModel(Ad=Ad, Bd=Bd, dt=dt, **parts)


def _continuous_ase(raw: RawMatrices, fit: AeroFit, airspeed: float, air_density: float,
                    actuator_time_constant: float) -> dict:
    """Continuous matrices and signal names of the ASE model (see :func:`ase_state_space`)."""
    nf = raw.n_modes
    nc = raw["D1jc"].shape[1]
    nl = len(fit.modes.poles)
    b = 0.5 * float(raw["cref"])
    tb = b / airspeed                      # seconds per unit reduced time
    qdyn = 0.5 * air_density * airspeed**2
    gust = fit.gust
    n_groups = len(gust.group_delays)
    n_delay = int(np.sum(gust.group_orders))
    ngl = len(gust.groups.poles)

    # ---- state layout ----
    sizes = {"q": nf, "qd": nf, "lag_q": nl * nf, "lag_c": nl * nc, "gust_delay": n_delay,
             "gust_lag": ngl * n_groups, "act": nc}
    offsets, start = {}, 0
    for name, size in sizes.items():
        offsets[name] = np.arange(start, start + size)
        start += size
    nx, nu = start, 1 + nc
    iq, iqd, iact = offsets["q"], offsets["qd"], offsets["act"]
    lag_q = offsets["lag_q"].reshape(nl, nf)
    lag_c = offsets["lag_c"].reshape(nl, nc)

    A = np.zeros((nx, nx))
    B = np.zeros((nx, nu))

    # Linear maps for derived signals, as (row over states, row over inputs) pairs.
    # flap deflection u = act states; flap rate u' = (u_cmd - u) / tau
    rate_x = np.zeros((nc, nx))
    rate_x[:, iact] = -np.eye(nc) / actuator_time_constant
    rate_u = np.zeros((nc, nu))
    rate_u[:, 1:] = np.eye(nc) / actuator_time_constant

    # gust delays: group g's delayed gust y_g = C_g x_g with x_g' = (A_g x_g + B_g alpha) / tb, the strictly
    # proper Pade approximant in reduced time; its rate is therefore tb y_g' = C_g A_g x_g + C_g B_g alpha
    from scipy.signal import tf2ss

    eye = np.eye(nx)
    group_x = np.zeros((n_groups, nx))
    group_rate_x = np.zeros((n_groups, nx))  # tb * d/dt of the delayed gust
    group_rate_u = np.zeros((n_groups, nu))
    delay_states = iter(np.split(offsets["gust_delay"], np.cumsum(gust.group_orders)[:-1]))
    for g, (T, order) in enumerate(zip(gust.group_delays, gust.group_orders)):
        num, den = pade_delay_coefficients(T, order)
        Ag, Bg, Cg, _ = tf2ss(num[::-1], den[::-1])
        idx = next(delay_states)
        A[np.ix_(idx, idx)] = Ag / tb
        B[idx, 0] = Bg[:, 0] / tb
        group_x[g, idx] = Cg[0]
        group_rate_x[g, idx] = Cg[0] @ Ag
        group_rate_u[g, 0] = float(Cg[0] @ Bg[:, 0])
    gust_lags = offsets["gust_lag"].reshape(ngl, n_groups)
    G_lag = gust.groups.lag_terms             # (ngl, rows, n_groups)
    gust_force_x = gust.groups.term("A0") @ group_x + gust.groups.term("A1") @ group_rate_x
    gust_force_u = gust.groups.term("A1") @ group_rate_u
    for l, gamma in enumerate(gust.groups.poles):
        A[gust_lags[l]] += gamma / tb * (group_x - eye[gust_lags[l]])
        gust_force_x += G_lag[l] @ (group_x - eye[gust_lags[l]])

    # ---- aerodynamic force (rows: nf modal + 6 loads) excluding the modal acceleration term ----
    rows = nf + 6
    F_x = np.zeros((rows, nx))
    F_u = np.zeros((rows, nu))
    F_x[:, iq] += fit.modes.term("A0")
    F_x[:, iqd] += tb * fit.modes.term("A1")
    for l in range(nl):
        F_x[:, lag_q[l]] += fit.modes.lag_terms[l]
        F_x[:, lag_c[l]] += fit.flaps.lag_terms[l]
    F_x[:, iact] += fit.flaps.term("A0")
    F_x += tb * fit.flaps.term("A1") @ rate_x
    F_u += tb * fit.flaps.term("A1") @ rate_u
    F_x += gust_force_x
    F_u += gust_force_u
    F_x *= qdyn
    F_u *= qdyn
    A2 = qdyn * tb**2 * fit.modes.term("A2")  # (rows, nf): aerodynamic force per modal acceleration

    # ---- structural dynamics: (M - A2_ff) q'' = -K q - B q' + F ----
    Mbar = raw["Mff"] - A2[:nf]
    qdd_x = F_x[:nf].copy()
    qdd_x[:, iq] -= raw["Kff"]
    qdd_x[:, iqd] -= raw["Bff"]
    qdd_u = F_u[:nf]
    qdd_x = np.linalg.solve(Mbar, qdd_x)
    qdd_u = np.linalg.solve(Mbar, qdd_u)
    A[np.ix_(iq, iqd)] = np.eye(nf)
    A[iqd] = qdd_x
    B[iqd] = qdd_u
    # lag states: x_l' = q' - (beta_l / tb) x_l, y_l' = u' - (beta_l / tb) y_l
    for l, beta in enumerate(fit.modes.poles):
        A[np.ix_(lag_q[l], iqd)] += np.eye(nf)
        A[np.ix_(lag_q[l], lag_q[l])] += -beta / tb * np.eye(nf)
        A[lag_c[l]] += rate_x
        B[lag_c[l]] += rate_u
        A[np.ix_(lag_c[l], lag_c[l])] += -beta / tb * np.eye(nc)
    A[np.ix_(iact, iact)] = -np.eye(nc) / actuator_time_constant
    B[iact, 1:] = np.eye(nc) / actuator_time_constant

    # ---- outputs ----
    PHI = raw["PHIgf"]
    acc_map = raw["Tsg"] @ PHI                          # (10, nf)
    inertia_map = raw["Rwr"] @ raw["Mgg"] @ PHI         # (6, nf)
    load_x = F_x[nf:] + (A2[nf:] - inertia_map) @ qdd_x
    load_u = F_u[nf:] + (A2[nf:] - inertia_map) @ qdd_u
    eye = np.eye(nx)
    C = np.vstack([eye[iq], eye[iqd], qdd_x, acc_map @ qdd_x, load_x, eye[iact]])
    D = np.vstack([np.zeros((2 * nf, nu)), qdd_u, acc_map @ qdd_u, load_u, np.zeros((nc, nu))])
    outputs = ([f"q{i + 1:02d}" for i in range(nf)] + [f"qd{i + 1:02d}" for i in range(nf)]
               + [f"qdd{i + 1:02d}" for i in range(nf)] + [f"acc_{s}" for s in SENSOR_NAMES]
               + list(ROOT_LOAD_NAMES) + list(FLAP_NAMES[:nc]))
    output_units = (["1"] * nf + ["1/s"] * nf + ["1/s^2"] * nf + ["m/s^2"] * len(SENSOR_NAMES)
                    + ["N", "N", "N", "N m", "N m", "N m"] + ["rad"] * nc)
    states = ([f"q{i + 1:02d}" for i in range(nf)] + [f"qd{i + 1:02d}" for i in range(nf)]
              + [f"lag{l + 1}_q{i + 1:02d}" for l in range(nl) for i in range(nf)]
              + [f"lag{l + 1}_{FLAP_NAMES[c]}" for l in range(nl) for c in range(nc)]
              + [f"gust_delay{g + 1}_{i + 1}" for g, n in enumerate(gust.group_orders) for i in range(n)]
              + [f"gust_lag{l + 1}_group{g + 1}" for l in range(ngl) for g in range(n_groups)]
              + [f"act{c + 1}" for c in range(nc)])
    groups = (["structure"] * 2 * nf + ["modal_lag"] * nl * nf + ["flap_lag"] * nl * nc
              + ["gust"] * (n_delay + ngl * n_groups) + ["actuator"] * nc)
    return dict(
        A=A, B=B, C=C, D=D, states=tuple(states),
        inputs=("gust_angle",) + tuple(f"{f}_cmd" for f in FLAP_NAMES[:nc]),
        outputs=tuple(outputs), input_units=("rad",) * nu, output_units=tuple(output_units),
        state_groups=tuple(groups), airspeed=float(airspeed),
        attrs={"air_density_kgm3": float(air_density), "n_modes": nf, "n_lags": nl,
               "actuator_time_constant_s": float(actuator_time_constant),
               "dynamic_pressure_pa": float(qdyn)},
    )


def aeroelastic_system_matrix(raw: RawMatrices, fit: AeroFit, airspeed: float, air_density: float) -> np.ndarray:
    """The flutter/divergence system: structure and modal lags only (flaps fixed, no gust), (n, n)."""
    parts = _continuous_ase(raw, fit, airspeed, air_density, actuator_time_constant=0.01)
    keep = np.array([g in ("structure", "modal_lag") for g in parts["state_groups"]])
    return parts["A"][np.ix_(keep, keep)]
