"""The SAC reward's objective as a linear-quadratic design problem.

The reward (paper Eqs. 20-22) penalises, per 1 ms step, ``w_s sum acc^2 + w_is sum (int acc dt)^2 +
w_a sum delta_deg^2`` over the observed accelerometers and the active flaps, while the training chirp sweeps
the gust angle linearly from ``f0`` to ``f1``. A linear sweep spends equal time in every frequency band, so
over the sweep it excites the loop like a random gust with a flat spectrum on ``[f0, f1]`` and the same RMS
(``amplitude / sqrt(2)``). That turns the episode objective into an H2 norm:

- performance output ``z = [sqrt(w_s) acc, sqrt(w_is) xi, sqrt(w_a) * 180/pi * delta]`` where
  ``xi' = acc - w_leak xi`` is the integrated acceleration (a slow leak stands in for the reset of the
  integral at the start of every episode and keeps the norm finite);
- gust shaping filter: unit-variance discrete white noise -> gust angle with flat spectrum up to ``f1``
  (4th-order Butterworth) and high-pass below ``f0``, scaled to the chirp's RMS.

With that scaling ``trace(Cz P Cz^T)`` is the expected per-step value of ``W^T J``; times the number of sweep
steps it is the chirp episode's sum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.io.ase_model import discretise_zoh


@dataclass(frozen=True)
class RewardObjective:
    """Weights and gust band of the reward (flap penalty in degrees, accelerations in SI)."""

    w_acc: float = 0.1
    w_int_acc: float = 0.1
    w_flap: float = 0.1  # divided by the number of active flaps (paper Eq. 22)
    integrator_leak_hz: float = 0.05
    band_hz: tuple[float, float] = (0.1, 25.0)
    gust_amplitude_rad: float = np.deg2rad(1.0)


@dataclass(frozen=True)
class DesignPlant:
    """Discrete augmented plant for synthesis: ``x+ = A x + Bw w + Bu u``, ``y = Cy x``, ``z = Cz x + Dzu u``.

    ``w`` is unit-variance white noise into the gust filter, ``u`` the flap commands [rad], ``y`` the
    controller's observations (physical units), ``z`` the weighted performance output. State order:
    plant states, gust filter states, acceleration integrators. Shapes: A (n, n), Bw (n, 1), Bu (n, n_u),
    Cy (n_y, n), Cz (n_z, n), Dzu (n_z, n_u).
    """

    A: np.ndarray
    Bw: np.ndarray
    Bu: np.ndarray
    Cy: np.ndarray
    Cz: np.ndarray
    Dzu: np.ndarray
    dt: float
    observation_names: tuple[str, ...]
    command_names: tuple[str, ...]
    n_plant_states: int


def gust_shaping_filter(objective: RewardObjective, dt: float) -> tuple[np.ndarray, ...]:
    """Continuous (A, B, C) from unit-variance discrete white noise to the gust angle [rad].

    Flat spectrum on the chirp band: Butterworth low-pass (order 4) at ``f1`` times a first-order high-pass at
    ``f0``; the gain gives ``rms = amplitude/sqrt(2)`` for white noise of variance 1 per sample ``dt``
    (a discrete white sequence has two-sided density ``dt`` per Hz).
    """
    from scipy.signal import butter, tf2ss

    f0, f1 = objective.band_hz
    b_lp, a_lp = butter(4, 2 * np.pi * f1, btype="low", analog=True)
    w0 = 2 * np.pi * f0
    num = np.polymul(b_lp, [1.0, 0.0])
    den = np.polymul(a_lp, [1.0, w0])
    A, B, C, D = tf2ss(num, den)
    gain = objective.gust_amplitude_rad / np.sqrt(2.0) / np.sqrt(2.0 * dt * (f1 - f0))
    return A, B * gain, C, D * gain


def augment_with_objective(A: np.ndarray, B_gust: np.ndarray, B_cmd: np.ndarray, C_obs: np.ndarray,
                           C_acc: np.ndarray, C_flap: np.ndarray, D_gust: dict[str, np.ndarray],
                           objective: RewardObjective, dt: float, observation_names, command_names,
                           D_cmd: dict[str, np.ndarray] | None = None) -> DesignPlant:
    """Build the discrete :class:`DesignPlant` from a continuous plant.

    ``A`` (n, n); ``B_gust`` (n, 1) from the gust angle; ``B_cmd`` (n, n_u); ``C_obs`` (n_y, n) observations;
    ``C_acc`` (n_acc, n) penalised accelerations; ``C_flap`` (n_u, n) penalised flap deflections [rad].
    ``D_gust`` holds the gust feed-through columns ``{"obs": (n_y, 1), "acc": (n_acc, 1), "flap": (n_u, 1)}``
    (accelerations respond instantly to the gust force); behind the strictly proper shaping filter they become
    state couplings. ``D_cmd`` holds the command feed-through (same keys, (., n_u)), e.g. flap inertia and
    aerodynamic terms in the accelerations: as in the closed-loop simulator, the sensors see it one sample
    late (``y[k] = C x[k] + D u[k-1]``), so the plant gets ``n_u`` delay states holding ``u[k-1]``; the
    penalised accelerations and their integrals use the current command.
    """
    n = A.shape[0]
    Af, Bf, Cf, Df = gust_shaping_filter(objective, dt)
    if np.any(Df):
        raise ValueError("gust shaping filter must be strictly proper")
    nf, n_acc, n_u = Af.shape[0], C_acc.shape[0], B_cmd.shape[1]
    w_leak = 2 * np.pi * objective.integrator_leak_hz
    n_aug = n + nf + n_acc
    Ac = np.zeros((n_aug, n_aug))
    Ac[:n, :n] = A
    Ac[:n, n:n + nf] = B_gust @ Cf  # the filter output drives the plant's gust input
    Ac[n:n + nf, n:n + nf] = Af
    Ac[n + nf:, :n] = C_acc  # xi' = acc - w_leak xi
    Ac[n + nf:, n:n + nf] = D_gust["acc"] @ Cf
    Ac[n + nf:, n + nf:] = -w_leak * np.eye(n_acc)
    Bc = np.zeros((n_aug, 1 + n_u))
    Bc[n:n + nf, :1] = Bf
    Bc[:n, 1:] = B_cmd
    if D_cmd is not None:
        Bc[n + nf:, 1:] = D_cmd["acc"]
    Ad, Bd = discretise_zoh(Ac, Bc, dt)

    n_a = C_flap.shape[0]
    Cz = np.zeros((2 * n_acc + n_a, n_aug))
    Cz[:n_acc, :n] = np.sqrt(objective.w_acc) * C_acc
    Cz[:n_acc, n:n + nf] = np.sqrt(objective.w_acc) * D_gust["acc"] @ Cf
    Cz[n_acc:2 * n_acc, n + nf:] = np.sqrt(objective.w_int_acc) * np.eye(n_acc)
    Cz[2 * n_acc:, :n] = np.sqrt(objective.w_flap / n_a) * np.rad2deg(1.0) * C_flap
    Cz[2 * n_acc:, n:n + nf] = np.sqrt(objective.w_flap / n_a) * np.rad2deg(1.0) * D_gust["flap"] @ Cf
    Cy = np.zeros((C_obs.shape[0], n_aug))
    Cy[:, :n] = C_obs
    Cy[:, n:n + nf] = D_gust["obs"] @ Cf
    Dzu = np.zeros((Cz.shape[0], n_u))
    Bw, Bu = Bd[:, :1], Bd[:, 1:]
    if D_cmd is not None and np.any(D_cmd["obs"]):
        Dzu[:n_acc] = np.sqrt(objective.w_acc) * D_cmd["acc"]
        Dzu[2 * n_acc:] = np.sqrt(objective.w_flap / n_a) * np.rad2deg(1.0) * D_cmd["flap"]
        Ad = np.block([[Ad, np.zeros((n_aug, n_u))], [np.zeros((n_u, n_aug + n_u))]])
        Bw = np.vstack([Bw, np.zeros((n_u, 1))])
        Bu = np.vstack([Bu, np.eye(n_u)])
        Cy = np.hstack([Cy, D_cmd["obs"]])
        Cz = np.hstack([Cz, np.zeros((Cz.shape[0], n_u))])
    return DesignPlant(A=Ad, Bw=Bw, Bu=Bu, Cy=Cy, Cz=Cz, Dzu=Dzu, dt=dt,
                       observation_names=tuple(observation_names), command_names=tuple(command_names),
                       n_plant_states=n)


def design_plant_from_model(model, observation_names, command_names, acc_names, flap_names,
                            objective: RewardObjective) -> DesignPlant:
    """:class:`DesignPlant` of an :class:`~pipeline.io.ase_model.ASEModel` for one actuator set."""
    iu_g = model.input_index("gust_angle")
    iu_c = np.atleast_1d(model.input_index(list(command_names)))
    rows = {name: model.output_index(list(names)) for name, names in
            (("obs", observation_names), ("acc", acc_names), ("flap", flap_names))}
    D_gust = {key: model.D[iy][:, [iu_g]] for key, iy in rows.items()}
    D_cmd = {key: model.D[np.ix_(iy, iu_c)] for key, iy in rows.items()}
    return augment_with_objective(model.A, model.B[:, [iu_g]], model.B[:, iu_c], model.C[rows["obs"]],
                                  model.C[rows["acc"]], model.C[rows["flap"]], D_gust, objective, model.dt,
                                  observation_names, command_names, D_cmd)
