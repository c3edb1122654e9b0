"""Configuration -> baseline designs: validates ``cfg.baselines`` and runs every synthesis.

Each design returns a :class:`Baseline`: the controller (ready to save and to run through any scenario), its
family, its actuator set and the wall time its synthesis took (the "design effort" the issue compares with
training time).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from pipeline.model.responses import first_bending_frequency
from pipeline.sim.stability import closed_loop_matrix, spectral_radius
from pipeline.sim.controllers import LinearStateSpaceController, StaticGainController
from pipeline.baselines.damper import tune_damper
from pipeline.baselines.lqg import design_lqg, reduced_design_plant
from pipeline.baselines.objective import RewardObjective, design_plant_from_model
from pipeline.baselines.static_gain import h2_cost_and_gradient, optimise_static_gain
from pipeline.settings import BaselinesConfig, GustConfig


@dataclass(frozen=True)
class Baseline:
    """One designed controller with its provenance."""

    name: str
    family: str  # static_gain | damper | lqg
    actuator_set: str
    controller: object
    design_wall_time_s: float
    design_info: dict


@dataclass(frozen=True)
class BaselineSettings:
    """Validated ``cfg.baselines`` (SI units, radians)."""

    sensors: tuple[str, ...]
    actuator_sets: dict[str, tuple[str, ...]]
    command_limit: float
    reference_hz: float
    first_mode_band_hz: tuple[float, float]
    analysis_band_hz: tuple[float, float]
    margin_freqs_hz: np.ndarray
    objective: RewardObjective
    static_variants: dict[str, dict]
    static_max_iter: int
    static_design_order: int
    damper: dict
    lqg: dict
    design_airspeed: float
    check_airspeeds: tuple[float, ...]


def settings_from_config(baselines: BaselinesConfig, gust: GustConfig, design_airspeed_ms: float,
                         reference_hz: float) -> BaselineSettings:
    """The baselines' settings in SI units from the typed ``baselines`` and ``gust`` groups (validated by
    :mod:`pipeline.settings` when the config was loaded; a DictConfig of them works too), the design airspeed
    ``flow.airspeed_ms`` [m/s] and the run's reference frequency [Hz]
    (:func:`pipeline.model.responses.reference_frequency`)."""
    from omegaconf import OmegaConf

    b = OmegaConf.to_container(OmegaConf.structured(baselines), resolve=True)
    sensors = tuple(b["sensors"])
    sets = {name: tuple(flaps) for name, flaps in b["actuator_sets"].items()}
    limit = float(b["command_limit_deg"])
    band = tuple(float(x) for x in b["analysis_band_hz"])
    grid = b["margin_grid"]
    o = b["objective"]
    objective = RewardObjective(w_acc=float(o["w_acc"]), w_int_acc=float(o["w_int_acc"]),
                                w_flap=float(o["w_flap_total"]), integrator_leak_hz=float(o["integrator_leak_hz"]),
                                band_hz=band, gust_amplitude_rad=np.deg2rad(float(gust.chirp.amplitude_deg)))
    check = tuple(float(v) for v in b["check_airspeeds_ms"])
    design = float(design_airspeed_ms)
    return BaselineSettings(
        sensors=sensors, actuator_sets=sets, command_limit=np.deg2rad(limit),
        reference_hz=float(reference_hz),
        first_mode_band_hz=tuple(float(x) for x in b["first_mode_band_hz"]), analysis_band_hz=band,
        margin_freqs_hz=np.geomspace(float(grid["f_min_hz"]), float(grid["f_max_hz"]), int(grid["points"])),
        objective=objective, static_variants=b["static_gain"]["variants"],
        static_max_iter=int(b["static_gain"]["max_iter"]),
        static_design_order=int(b["static_gain"]["design_order"]), damper=b["damper"], lqg=b["lqg"],
        design_airspeed=design, check_airspeeds=check)


def _names(settings: BaselineSettings, set_name: str) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    flaps = settings.actuator_sets[set_name]
    return settings.sensors + flaps, tuple(f"{f}_cmd" for f in flaps), flaps


def _with_input_gain(plant, factor: float):
    return dataclasses.replace(plant, Bu=plant.Bu * factor)


def observation_noise(settings: BaselineSettings, observation_names) -> np.ndarray:
    """Measurement-noise level of each observation [m/s^2 or rad]: the scaling used for model reduction."""
    q = settings.lqg
    return np.array([float(q["acc_noise_ms2"]) if n in settings.sensors else np.deg2rad(float(q["flap_noise_deg"]))
                     for n in observation_names])


def design_static_gains(settings: BaselineSettings, models: dict[float, object],
                        loop_models: dict[float, object] | None = None) -> list[Baseline]:
    """Every static-gain variant for every actuator set.

    ``loop_models`` (default ``models``): the loops the optimiser's accepted gains must be stable on at the design
    airspeeds -- the implementation loop (:meth:`~pipeline.sim.implementation.ImplementationPlant.loop_model`,
    delays included), so a gain is optimised with the delays it will meet.

    The gains are optimised on balanced-residualised models of ``static_design_order`` states (the H2 cost
    of the full ~245-state design plant costs 0.4 s per evaluation, of the reduced one about a millisecond)
    and then checked on the full models: ``info`` reports the nominal cost on both, and the stage's linear
    evaluation (stability, margins, reductions) is always on the full model.
    """
    out = []
    for set_name in settings.actuator_sets:
        obs, cmds, flaps = _names(settings, set_name)
        start = time.perf_counter()
        reduced = {v: reduced_design_plant(models[v], obs, cmds, settings.sensors, flaps, settings.objective,
                                           settings.static_design_order, observation_noise(settings, obs),
                                           settings.command_limit)[0]
                   for v in settings.check_airspeeds}
        reduction_time = (time.perf_counter() - start) / len(settings.static_variants)  # shared by the variants
        nominal = design_plant_from_model(models[settings.design_airspeed], obs, cmds, settings.sensors, flaps,
                                          settings.objective)
        open_loop_full = h2_cost_and_gradient(nominal, np.zeros((len(cmds), len(obs))))[0]
        for variant, spec in settings.static_variants.items():
            # the design airspeed first: the optimiser scales its variables on the first plant
            speeds = sorted((float(v) for v in spec["design_airspeeds_ms"]),
                            key=lambda v: (v != settings.design_airspeed, v))
            factors = [float(g) for g in spec["input_gain_factors"]]
            plants = [_with_input_gain(reduced[v], g) for v in speeds for g in factors]

            checked = loop_models or models

            def stable_on_full_models(K, speeds=speeds, factors=factors):
                return all(spectral_radius(closed_loop_matrix(checked[v], obs, cmds, g * K)) < 1.0
                           for v in speeds for g in factors)

            design = optimise_static_gain(plants, settings.command_limit, max_iter=settings.static_max_iter,
                                          accept=stable_on_full_models)
            info = {"variant": variant, "design_airspeeds_ms": speeds,
                    "input_gain_factors": [float(g) for g in spec["input_gain_factors"]],
                    "design_order": int(plants[0].n_plant_states),
                    "h2_cost_closed_loop": h2_cost_and_gradient(nominal, design.gain)[0],
                    "h2_cost_open_loop": open_loop_full,
                    "h2_cost_closed_loop_reduced_model": design.cost,
                    "h2_cost_open_loop_reduced_model": design.open_loop_cost,
                    "iterations": design.iterations, "converged": design.converged,
                    "iterations_backtracked_for_full_model_stability": design.iterations_backtracked,
                    "optimiser_message": design.message}
            controller = StaticGainController(design.gain, obs, cmds, models[settings.design_airspeed].dt,
                                              settings.command_limit, info=info)
            out.append(Baseline(f"static_{variant}_{set_name}", "static_gain", set_name, controller,
                                design.wall_time_s + reduction_time, info))
    return out


def design_damper(settings: BaselineSettings, model) -> Baseline:
    """The classical damper on its one flap, tuned at the design airspeed."""
    d = settings.damper
    set_name = d["actuator_set"]
    obs, cmds, _ = _names(settings, set_name)
    weights = np.array([float(d["sensor_weights"].get(n, 0.0)) for n in obs])
    f1 = first_bending_frequency(model, settings.first_mode_band_hz)
    g = d["gain_grid"]
    design = tune_damper(model, obs, cmds[0], weights, f1, settings.reference_hz, float(d["bandpass_damping"]),
                         float(d["integrator_leak_hz"]), float(d["min_gain_margin_db"]),
                         float(d["min_phase_margin_deg"]), np.geomspace(float(g["min"]), float(g["max"]), int(g["points"])),
                         np.asarray(d["centre_factors"], float), settings.margin_freqs_hz)
    info = {"gain_rad_per_ms": design.gain, "bandpass_centre_hz": design.centre_hz, "first_mode_hz": f1,
            "sensor_weights": dict(d["sensor_weights"]), "candidates_tried": design.candidates_tried,
            "gain_at_grid_edge": bool(np.isclose(abs(design.gain), float(g["max"])))}
    A, B, C, D = design.controller_ss
    controller = LinearStateSpaceController(A, B, C, D, obs, cmds, model.dt, settings.command_limit, info=info)
    return Baseline(f"damper_{set_name}", "damper", set_name, controller, design.wall_time_s, info)


def design_lqgs(settings: BaselineSettings, model) -> list[Baseline]:
    """LQG for every actuator set at the design airspeed."""
    q = settings.lqg
    out = []
    for set_name in settings.actuator_sets:
        obs, cmds, flaps = _names(settings, set_name)
        d = design_lqg(model, obs, cmds, settings.sensors, flaps, settings.objective, int(q["reduced_order"]),
                       float(q["command_weight_per_deg2"]), float(q["input_noise_deg"]), float(q["acc_noise_ms2"]),
                       float(q["flap_noise_deg"]), settings.command_limit)
        hsv = d.hankel_singular_values
        info = {"reduced_order": d.reduced_order, "controller_states": int(d.controller_ss[0].shape[0]),
                "hankel_singular_values": hsv[:min(len(hsv), 40)].tolist(),
                "truncation_error_bound": 2.0 * float(np.sum(hsv[d.reduced_order:]))}
        A, B, C, D = d.controller_ss
        controller = LinearStateSpaceController(A, B, C, D, obs, cmds, model.dt, settings.command_limit,
                                                E=d.anti_windup, info=info)
        out.append(Baseline(f"lqg_{set_name}", "lqg", set_name, controller, d.wall_time_s, info))
    return out


def design_all(settings: BaselineSettings, models: dict[float, object],
               loop_models: dict[float, object] | None = None) -> list[Baseline]:
    """All baselines: static gains (accepted only where stable on ``loop_models``), damper, LQG."""
    design_model = models[settings.design_airspeed]
    return (design_static_gains(settings, models, loop_models) + [design_damper(settings, design_model)]
            + design_lqgs(settings, design_model))
