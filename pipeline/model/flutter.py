"""Flutter and divergence analysis of any wing config: the stability sweep of ``assemble``, on its own.

    python -m pipeline.model.flutter wing=goland flow=goland      # the Goland benchmark (docs/model.md)
    python -m pipeline.model.flutter                              # the demonstrator, as assemble sees it
    python -m pipeline.model.flutter model.source=file paths.raw_matrices=data/raw/mywing.mat
    python -m pipeline.model.flutter wing=goland flow=goland --plot vg.png --json flutter.json

Arguments are Hydra overrides of ``conf/`` (composed in memory; ``params.yaml`` is not touched). With
``model.source=demonstrator`` the raw matrices of ``wing`` are computed in memory (nothing is written), with
``model.source=file`` they are read from ``paths.raw_matrices``. The aerodynamics are fitted with ``model.rfa``,
the sweep runs over ``model.stability`` (airspeeds taken from the wing's ``stability_sweep``) at
``flow.air_density_kgm3``, and the verdict of :mod:`pipeline.model.stability` is printed: flutter speed,
frequency and mode, divergence, and the modes whose reduced frequency leaves the aerodynamic table.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Sequence

import numpy as np

from pipeline.settings import FlowConfig, ModelConfig, group
from pipeline.settings.model import StabilityConfig
from pipeline.model.assembly import AeroFit, aeroelastic_system_matrix
from pipeline.model.stability import StabilityResult, stability_analysis, wind_off_modes


def stability_airspeeds(cfg_stability) -> np.ndarray:
    """The sweep's airspeeds [m/s] from ``airspeed_min_ms``, ``airspeed_max_ms``, ``airspeed_step_ms`` of the
    typed ``model.stability`` group (:class:`~pipeline.settings.model.StabilityConfig`, which checks them)."""
    st = group(cfg_stability, StabilityConfig, "model.stability")
    lo, hi, step = float(st.airspeed_min_ms), float(st.airspeed_max_ms), float(st.airspeed_step_ms)
    return np.arange(lo, hi + 0.5 * step, step)


def analyse_stability(raw, fit: AeroFit, air_density: float, cfg_stability: StabilityConfig) -> StabilityResult:
    """Flutter/divergence sweep of raw matrices ``raw`` with the fitted aerodynamics ``fit`` at
    ``air_density`` [kg/m^3] over the airspeeds of ``cfg_stability`` (``model.stability``)."""
    airspeeds = stability_airspeeds(cfg_stability)
    tolerance = group(cfg_stability, StabilityConfig, "model.stability").damping_tolerance
    omega, shapes = wind_off_modes(raw["Mff"], raw["Kff"])
    return stability_analysis(lambda U: aeroelastic_system_matrix(raw, fit, U, air_density), airspeeds, omega,
                              semi_chord=0.5 * float(raw["cref"]), k_max=float(np.max(raw["kred"])),
                              damping_tolerance=float(tolerance), wind_off_shapes=shapes)


def _raw_for(cfg):
    from pipeline.io.raw_matrices import RawMatrices, load_raw_matrices, validate_raw_matrices
    from pipeline.model.raw_matrices import raw_matrices
    from pipeline.model.inputs import model_source, raw_matrices_path
    from pipeline.model.wing import wing_from_config

    from pipeline.settings import PathsConfig

    model = group(cfg.model, ModelConfig, "model")
    if model_source(model) == "file":
        return load_raw_matrices(raw_matrices_path(model, group(cfg.paths, PathsConfig, "paths")))
    wing = wing_from_config(cfg.wing)
    mach = float(group(cfg.flow, FlowConfig, "flow").mach)
    matrices = validate_raw_matrices(raw_matrices(wing, mach), f"wing {wing.name} (in memory)")
    return RawMatrices(m=matrices, meta={"wing": wing.name}, source=f"wing={wing.name}")


def flutter_of_config(cfg) -> tuple[Any, StabilityResult]:
    """Raw matrices and stability verdict of a composed config (its typed ``wing``, ``flow`` and ``model``
    groups; nothing is written)."""
    from pipeline.model.inputs import check_flow, lag_poles_from_config
    from pipeline.model.assembly import fit_aerodynamics, generalised_aero_forces
    from pipeline.model.rfa import default_lag_poles

    rho = check_flow(group(cfg.flow, FlowConfig, "flow"))[1]
    model = group(cfg.model, ModelConfig, "model")
    raw = _raw_for(cfg)
    rfa = model.rfa
    gaf = generalised_aero_forces(raw, int(rfa.gust_groups))
    fit = fit_aerodynamics(gaf, lag_poles_from_config(rfa, raw["kred"]),
                           default_lag_poles(raw["kred"], int(rfa.gust_n_lags)), float(rfa.gust_delay_tolerance))
    return raw, analyse_stability(raw, fit, rho, model.stability)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. wing=goland flow=goland")
    parser.add_argument("--plot", help="write the V-g / V-f diagram to this image file")
    parser.add_argument("--json", help="write the verdict (the stability keys of metrics/model.json) here")
    args = parser.parse_args(argv)
    from pipeline.io.stage import stage_main

    return stage_main("flutter", lambda: _analyse(args))


def _analyse(args) -> int:
    from pipeline.config import compose_config

    cfg = compose_config(args.overrides)
    raw, result = flutter_of_config(cfg)
    omega, _ = wind_off_modes(raw["Mff"], raw["Kff"])
    print(f"{raw.source}: {raw.n_modes} modes, rho = {float(cfg.flow.air_density_kgm3):g} kg/m^3, "
          f"airspeeds {result.airspeeds[0]:g}-{result.airspeeds[-1]:g} m/s "
          f"(step {result.airspeeds[1] - result.airspeeds[0] if len(result.airspeeds) > 1 else 0:g})")
    print("wind-off frequencies [rad/s]: " + ", ".join(f"{w:.1f}" for w in omega))
    print(result.summary())
    if args.json:
        from pipeline.io.atomic import write_json

        write_json(args.json, {**result.metrics(), "wind_off_rad_s": omega.round(3).tolist(),
                               "air_density_kgm3": float(cfg.flow.air_density_kgm3)})
    if args.plot:
        from pathlib import Path

        from pipeline.model.figures import figure_vg_vf

        figure_vg_vf(result.airspeeds, result.damping, result.frequency_hz, result.flutter_speed, Path(args.plot))
    return 0


if __name__ == "__main__":
    sys.exit(main())
