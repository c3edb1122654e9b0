"""H2/LQG output feedback on a balanced-truncated model, discretised at the controller sample time.

Steps (one actuator set, one airspeed):

1. Channel selection and scaling: inputs ``[gust_angle, flap commands]`` scaled by the chirp amplitude and
   the authority, outputs (the controller's observations) scaled by their measurement-noise levels, so the
   Hankel singular values weigh every channel by what matters for estimation and control.
2. Balanced truncation to ``order`` states (:mod:`~pipeline.baselines.reduction`).
3. The reduced model gets the reward's gust filter and acceleration integrators
   (:func:`~pipeline.baselines.objective.augment_with_objective`) and is ZOH-discretised.
4. LQR (``control.dlqr``) on ``z^T z + u^T R u`` and a Kalman filter (``control.dlqe``) with the gust noise,
   a fictitious input noise (robustness at the plant input, as in loop-transfer recovery) and the sensor
   noise. The controller uses the current measurement (filter form)::

       x_f = x_p + M (y - Cy x_p),   u = -K x_f,   x_p+ = A x_f + Bu u

   i.e. ``A_c = (A - Bu K)(I - M Cy)``, ``B_c = (A - Bu K) M``, ``C_c = -K (I - M Cy)``, ``D_c = -K M`` and
   anti-windup ``E = Bu`` (the estimator is told the clipped command).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pipeline.baselines.objective import DesignPlant, RewardObjective, augment_with_objective
from pipeline.baselines.reduction import balanced_truncation


@dataclass(frozen=True)
class LQGDesign:
    """Controller matrices (A, B, C, D) and anti-windup ``E``; the reduced design plant and its order."""

    controller_ss: tuple
    anti_windup: np.ndarray
    design_plant: DesignPlant
    reduced_order: int
    hankel_singular_values: np.ndarray
    wall_time_s: float


def reduced_design_plant(model, observation_names, command_names, acc_names, flap_names,
                         objective: RewardObjective, order: int, output_scales: np.ndarray,
                         command_scale: float, method: str = "residualise") -> tuple[DesignPlant, np.ndarray]:
    """Balanced-truncated :class:`DesignPlant` of ``model``; also returns the Hankel singular values.

    ``output_scales`` (n_obs,) are the typical sizes of the observations (e.g. noise levels) used for
    scaling; ``acc_names`` and ``flap_names`` must be among ``observation_names``.
    """
    iu = np.atleast_1d(model.input_index(["gust_angle", *command_names]))
    iy = np.atleast_1d(model.output_index(list(observation_names)))
    in_scale = np.r_[objective.gust_amplitude_rad, np.full(len(command_names), command_scale)]
    out_scale = np.asarray(output_scales, dtype=float)
    B = model.B[:, iu] * in_scale[None, :]
    C = model.C[iy] / out_scale[:, None]
    D = model.D[np.ix_(iy, iu)] * in_scale[None, :] / out_scale[:, None]
    red = balanced_truncation(model.A, B, C, D, order, method)
    Br = red.B / in_scale[None, :]
    Cr = red.C * out_scale[:, None]
    Dr = red.D / in_scale[None, :] * out_scale[:, None]
    names = list(observation_names)
    ia = [names.index(n) for n in acc_names]
    i_f = [names.index(n) for n in flap_names]
    D_gust = {"obs": Dr[:, :1], "acc": Dr[ia, :1], "flap": Dr[i_f, :1]}
    D_cmd = {"obs": Dr[:, 1:], "acc": Dr[ia, 1:], "flap": Dr[i_f, 1:]}
    plant = augment_with_objective(red.A, Br[:, :1], Br[:, 1:], Cr, Cr[ia], Cr[i_f], D_gust, objective, model.dt,
                                   observation_names, command_names, D_cmd)
    return plant, red.hankel_singular_values


def lqg_controller(plant: DesignPlant, command_weight: np.ndarray, input_noise_var: np.ndarray,
                   measurement_noise_var: np.ndarray) -> tuple[tuple, np.ndarray, np.ndarray, np.ndarray]:
    """Filter-form discrete LQG controller for ``plant``.

    ``command_weight`` (n_u, n_u) is ``R`` [1/rad^2]; ``input_noise_var`` (n_u,) [rad^2] and
    ``measurement_noise_var`` (n_y,) [observation units^2] are per-sample variances. Returns
    ``((A_c, B_c, C_c, D_c), E, K_lqr, M_filter)``.
    """
    import control

    A, Bu, Cy = plant.A, plant.Bu, plant.Cy
    Q = plant.Cz.T @ plant.Cz
    N = plant.Cz.T @ plant.Dzu
    R = plant.Dzu.T @ plant.Dzu + np.asarray(command_weight)
    K, _, _ = control.dlqr(A, Bu, Q, R, N)
    G = np.hstack([plant.Bw, Bu])
    QN = np.diag(np.r_[1.0, np.asarray(input_noise_var, float)])
    RN = np.diag(np.asarray(measurement_noise_var, float))
    _, P, _ = control.dlqe(A, G, Cy, QN, RN)
    M = P @ Cy.T @ np.linalg.inv(Cy @ P @ Cy.T + RN)
    closed = A - Bu @ K
    eye = np.eye(A.shape[0])
    ss = (closed @ (eye - M @ Cy), closed @ M, -K @ (eye - M @ Cy), -K @ M)
    return ss, Bu.copy(), np.asarray(K), M


def design_lqg(model, observation_names, command_names, acc_names, flap_names, objective: RewardObjective,
               order: int, command_weight_per_deg2: float, input_noise_deg: float, acc_noise_ms2: float,
               flap_noise_deg: float, command_scale: float) -> LQGDesign:
    """Reduce, augment and synthesise the LQG controller for one actuator set (see module docstring)."""
    start = time.perf_counter()
    n_u = len(command_names)
    noise = np.array([acc_noise_ms2 if n in acc_names else np.deg2rad(flap_noise_deg) for n in observation_names])
    plant, hsv = reduced_design_plant(model, observation_names, command_names, acc_names, flap_names, objective,
                                      order, noise, command_scale)
    R = command_weight_per_deg2 * np.rad2deg(1.0) ** 2 * np.eye(n_u)
    ss, E, _, _ = lqg_controller(plant, R, np.full(n_u, np.deg2rad(input_noise_deg) ** 2), noise**2)
    return LQGDesign(controller_ss=ss, anti_windup=E, design_plant=plant, reduced_order=plant.n_plant_states,
                     hankel_singular_values=hsv, wall_time_s=time.perf_counter() - start)
