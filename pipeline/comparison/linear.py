"""Linearised loop checks of any controller: stability and margins at every airspeed, one method for all.

The models handed in are those of the loop being certified: the ``controllers`` stage hands in the
implementation loop (:meth:`~pipeline.sim.implementation.ImplementationPlant.loop_model`: identified dead time,
lag and scaling, sensor delay) at every airspeed of the envelope grid, so a baseline is judged on the loop the
tunnel will have, as the SAC policies are in ``verify``.

A linear baseline is analysed exactly through its own matrices (``state_space()``: a static gain has no
state, the damper and LQG have theirs). A controller without matrices -- a SAC actor -- is replaced by its
Jacobian at zero observation (:func:`pipeline.sim.stability.policy_jacobian`, the verify stage's
linearisation), a static gain. Either way the loop is analysed by the baselines' exact frequency-domain and
eigenvalue analysis (:func:`pipeline.baselines.evaluation.evaluate_controller`): closed-loop
spectral radius, first-bending-mode frequency and damping, loop-at-a-time margins at the plant input of every
command channel, and the linear WRBM reduction at the reference frequency.
"""

from __future__ import annotations

import numpy as np

from pipeline.baselines.evaluation import evaluate_controller
from pipeline.io import metric_keys as keys
from pipeline.verification.scenarios import jacobian_steps
from pipeline.sim.stability import linearised_controller, static_gain_state_space
from pipeline.settings import GustConfig
from pipeline.settings.verify import VerifyStabilityConfig


class LinearisedController:
    """The linear part of a controller for the analysis: names and ``state_space()`` (A, B, C, D)."""

    def __init__(self, controller, stability_cfg: VerifyStabilityConfig):
        self.observation_names = tuple(controller.observation_names)
        self.command_names = tuple(controller.command_names)
        if hasattr(controller, "state_space"):
            self._ss = controller.state_space()
            self.source = "controller matrices"
        else:
            linear, _ = linearised_controller(controller, jacobian_steps(controller, stability_cfg))
            self._ss = static_gain_state_space(linear) if isinstance(linear, np.ndarray) else linear
            self.source = "Jacobian at zero observation"

    def state_space(self):
        return tuple(m.copy() for m in self._ss)


def worst_margins(margins_by_channel: dict) -> dict:
    """The smallest gain margin (by magnitude: a negative one is a reduction margin) and the smallest phase
    margin over the command channels; ``None`` where no channel crosses."""
    gms = [m["gain_margin_db"] for m in margins_by_channel.values() if m["gain_margin_db"] is not None]
    pms = [m["phase_margin_deg"] for m in margins_by_channel.values() if m["phase_margin_deg"] is not None]
    return {"gain_margin_db": min(gms, key=abs) if gms else None,
            "phase_margin_deg": min(pms, key=abs) if pms else None}


def linear_checks(controller, models: dict, settings, first_mode_hz: float, gust_cfg: GustConfig,
                  stability_cfg: VerifyStabilityConfig) -> dict:
    """Per airspeed [m/s] of ``models``: the baselines' linear evaluation of the (linearised) controller
    (``gust_cfg``, ``stability_cfg``: the typed ``gust`` and ``verify.stability`` groups).

    Returns ``{"linearisation": <how>, "airspeeds": [evaluation dict per airspeed, ascending], "summary":
    {closed_loop_stable_<U>ms, spectral_radius_<U>ms, gain_margin_db_<U>ms, phase_margin_deg_<U>ms,
    first_mode_damping_<U>ms, ...}}``.
    """
    linear = LinearisedController(controller, stability_cfg)
    evaluations = [evaluate_controller(linear, models[u], settings, first_mode_hz, gust_cfg) for u in sorted(models)]
    summary = {}
    for e in evaluations:
        u = e["airspeed_ms"]
        worst = worst_margins(e["margins_at_plant_input"])
        summary[keys.per_airspeed("closed_loop_stable", u)] = e["stable"]
        summary[keys.per_airspeed("spectral_radius", u)] = e["spectral_radius"]
        summary[keys.per_airspeed("gain_margin_db", u)] = worst["gain_margin_db"]
        summary[keys.per_airspeed("phase_margin_deg", u)] = worst["phase_margin_deg"]
        summary[keys.per_airspeed("first_mode_damping", u)] = e["first_mode_closed_loop"]["damping_ratio"]
        disk = e.get("disk_margin") or {}
        summary[keys.per_airspeed("disk_gain_margin_db", u)] = disk.get("gain_margin_db")
        summary[keys.per_airspeed("disk_phase_margin_deg", u)] = disk.get("phase_margin_deg")
    summary["closed_loop_stable_all_airspeeds"] = all(e["stable"] for e in evaluations)
    return {"linearisation": linear.source, "airspeeds": evaluations, "summary": summary}
