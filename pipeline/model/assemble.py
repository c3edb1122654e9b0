"""Stage ``assemble``: raw matrices -> continuous and discrete ASE models at every airspeed, plus the model's
characteristics (RFA fit quality, stability over airspeed, Fig. 1) and ``metrics/model.json``.

    python -m pipeline.model.assemble

Reads ``paths.raw_matrices`` (ours from the ``demonstrator`` stage, or a user's own file in the same format),
``model``, ``flow``, ``gust``. Writes ``data/models/ase_<U>ms.nc`` per airspeed, ``data/models/aero_fit.nc``,
``data/models/stability.nc``, ``plots/model/*.png``, ``metrics/model.json`` -- all together or none
(:class:`~pipeline.io.stage.Stage`); the wall times of its parts go to ``metrics/timings/assemble.json``.
Input problems stop the stage before anything is written.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.config import config_hash, load_params
from pipeline.io.ase_model import model_path, save_ase_model
from pipeline.io.atomic import write_netcdf
from pipeline.io.headline import summary_file, write_metrics
from pipeline.io.provenance import CONFIG_ATTR
from pipeline.settings.model import models_made_with
from pipeline.io import metric_keys as keys
from pipeline.io.raw_matrices import load_raw_matrices
from pipeline.io.stage import Stage, stage_main
from pipeline.model import figures, sanity
from pipeline.model.assembly import ase_state_space, fit_aerodynamics, generalised_aero_forces
from pipeline.model.responses import (first_bending_frequency, flap_wrbm_authority, harmonic_wrbm_peak_to_peak,
                                      reference_frequency)
from pipeline.model.flutter import analyse_stability, stability_airspeeds
from pipeline.model.inputs import check_flow, lag_poles_from_config, raw_matrices_path
from pipeline.model.rfa import default_lag_poles
from pipeline.model.sensors import SensorFilter
from pipeline.settings import ModelConfig, PathsConfig, group

log = logging.getLogger("assemble")


def sensor_filter_from_config(cfg_model) -> SensorFilter | None:
    """``model.sensor_filter`` ({order, cutoff_hz} or null; the typed ``model`` group, whose schema checks the
    order and the cutoff below the Nyquist frequency) as a :class:`SensorFilter`."""
    node = group(cfg_model, ModelConfig, "model").sensor_filter
    return None if node is None else SensorFilter(int(node.order), float(node.cutoff_hz))


def check_model_config(cfg) -> tuple[list[float], float, float]:
    """``(airspeeds, density, dt)`` of the typed ``flow`` and ``model`` groups, before any file is read (the
    schema checked their values when the config was loaded; a plain mapping is checked here the same way)."""
    from pipeline.settings import FlowConfig

    airspeeds, rho = check_flow(group(cfg.flow, FlowConfig, "flow"))
    model = group(cfg.model, ModelConfig, "model")
    stability_airspeeds(model.stability)
    return airspeeds, rho, float(model.dt_s)


def run(cfg) -> dict:
    """Run the stage for a composed config; returns the metrics written."""
    plots = Path(cfg.paths.plots) / "model"
    metrics_file = Path(cfg.paths.metrics) / "model.json"
    with Stage("assemble", dirs=[cfg.paths.models, plots],
               files=[metrics_file, summary_file(metrics_file)],
               timings_dir=Path(cfg.paths.metrics) / "timings") as stage:
        return _run(cfg, stage, plots, metrics_file)


def _run(cfg, stage: Stage, plots: Path, metrics_file: Path) -> dict:
    with stage.timed("load_s"):
        airspeed_list, rho, dt = check_model_config(cfg)
        model_settings = group(cfg.model, ModelConfig, "model")
        raw = load_raw_matrices(raw_matrices_path(model_settings, group(cfg.paths, PathsConfig, "paths")))
        source = str(raw.source)
        sanity.check_natural_frequencies(source, raw["Kff"], raw["Mff"], model_settings.sanity.mode_hz)

    with stage.timed("rfa_s"):
        rfa_cfg = model_settings.rfa
        n_lags = len(rfa_cfg.lag_poles) if rfa_cfg.lag_poles is not None else int(rfa_cfg.n_lags)
        sanity.check_reduced_frequencies(source, raw["kred"], max(n_lags, int(rfa_cfg.gust_n_lags)))
        aero_inputs = {name: raw[name] for name in ("Qjj", "PHIgf", "D1jc", "D2jc", "D1jg", "D2jg", "Skj", "kred")}
        with sanity.numerical_step(source, "the generalised aerodynamic forces", aero_inputs):
            gaf = generalised_aero_forces(raw, int(rfa_cfg.gust_groups))
        sanity.check_finite(source, "the generalised aerodynamic forces", aero_inputs,
                            {"modes": gaf.modes, "flaps": gaf.flaps, "gust": gaf.gust})
        with sanity.numerical_step(source, "the rational function approximation", aero_inputs):
            poles = lag_poles_from_config(rfa_cfg, raw["kred"])
            fit = fit_aerodynamics(gaf, poles, default_lag_poles(raw["kred"], int(rfa_cfg.gust_n_lags)),
                                   float(rfa_cfg.gust_delay_tolerance))
    log.info("RFA: %d lag poles, max relative error %.4f", len(poles), fit.errors["max_rel_error"])
    sanity.check_rfa_error(source, fit.errors, raw["kred"], float(rfa_cfg.max_rel_error), aero_inputs)

    model_inputs = {**aero_inputs, "Kff": raw["Kff"], "Mff": raw["Mff"], "Bff": raw["Bff"]}
    with stage.timed("assembly_s"), sanity.numerical_step(source, "the state-space models", model_inputs):
        tau = float(cfg.model.actuator_time_constant_s)
        sensor_filter = sensor_filter_from_config(cfg.model)
        models = {U: ase_state_space(raw, fit, U, rho, tau, dt, sensor_filter) for U in airspeed_list}

    with stage.timed("stability_s"), sanity.numerical_step(source, "the stability analysis", model_inputs):
        stability = analyse_stability(raw, fit, rho, cfg.model.stability)
        airspeeds = stability.airspeeds
        wind_off = np.sqrt(np.clip(np.diag(raw["Kff"]) / np.diag(raw["Mff"]), 0, None))
    log.info("stability: %s", stability.summary())

    design = models[float(cfg.flow.airspeed_ms)]
    with sanity.numerical_step(source, "the design model's gust response", model_inputs):
        f_ref = reference_frequency(design, cfg.gust.reference_frequency_hz,
                                    cfg.gust.reference_frequency_resolution_hz)
        wrbm_1gen = harmonic_wrbm_peak_to_peak(design, f_ref, np.deg2rad(cfg.gust.one_generator_amplitude_deg))
        authority = flap_wrbm_authority(design, f_ref)
    sanity.check_design_model(source, design, float(cfg.flow.airspeed_ms), wrbm_1gen, authority,
                              model_settings.sanity)
    provenance = {"source": raw.meta.get("source", raw.source), "raw_matrices": str(raw.source),
                  "config_hash": config_hash({"model": cfg.model, "flow": cfg.flow}), "created_by": "pipeline.model.assemble",
                  CONFIG_ATTR: json.dumps(models_made_with(cfg), sort_keys=True)}
    metrics = {
        "n_states": design.n_states,
        "state_breakdown": design.state_breakdown(),
        "modes_hz": (wind_off / (2 * np.pi)).round(4).tolist(),
        "first_bending_hz": first_bending_frequency(design),
        "reference_frequency_hz": f_ref,
        keys.wrbm_p2p("open", f_ref, 1): wrbm_1gen,
        keys.wrbm_p2p("open", f_ref, 2): harmonic_wrbm_peak_to_peak(design, f_ref,
                                                                   np.deg2rad(cfg.gust.two_generator_amplitude_deg)),
        "rfa_max_rel_error": fit.errors["max_rel_error"],
        "rfa_rel_error_per_k": {name: fit.errors[name]["per_k"] for name in ("modes", "flaps", "gust")},
        **stability.metrics(),
        keys.flap_wrbm_authority(f_ref): authority,
        "first_bending_hz_by_airspeed": {f"{U:g}": first_bending_frequency(m) for U, m in models.items()},
    }

    # ---- write (everything computed; inputs validated) into the stage's staging folders ----
    with stage.timed("write_s"):
        _write(cfg, stage, raw, gaf, fit, models, design, airspeeds, stability, provenance, plots)
    write_metrics(stage, metrics_file, metrics)
    return metrics


def _write(cfg, stage: Stage, raw, gaf, fit, models, design, airspeeds, stability, provenance, plots) -> None:
    models_dir = stage.out(cfg.paths.models)
    plots = stage.out(plots)
    for U, model in models.items():
        model.attrs.update(provenance)
        save_ase_model(model, model_path(models_dir, U))
    write_netcdf(_aero_fit_dataset(gaf, fit, provenance), models_dir / "aero_fit.nc")
    write_netcdf(_stability_dataset(stability, provenance), models_dir / "stability.nc")
    fr = cfg.model.frequency_response
    freqs = np.linspace(fr.f_min_hz, fr.f_max_hz, int(fr.n_points))
    figures.figure_model_overview(design, freqs, plots / "fig1_model_overview.png")
    figures.figure_vg_vf(airspeeds, stability.damping, stability.frequency_hz, stability.flutter_speed,
                         plots / "vg_vf.png")
    nf = raw.n_modes
    figures.figure_rfa_fit(
        gaf.k,
        {"mode 1 -> mode 1": gaf.modes[:, 0, 0], "flap 4 -> WRBM": gaf.flaps[:, nf + 3, 3], "gust -> WRBM": gaf.gust[:, nf + 3]},
        {"mode 1 -> mode 1": lambda k: fit.modes.evaluate(k)[:, 0, 0],
         "flap 4 -> WRBM": lambda k: fit.flaps.evaluate(k)[:, nf + 3, 3],
         "gust -> WRBM": lambda k: fit.gust.evaluate(k)[:, nf + 3]},
        plots / "rfa_fit.png")
    figures.figure_wing_layout(raw, plots / "wing_layout.png")


def _aero_fit_dataset(gaf, fit, provenance) -> xr.Dataset:
    nf = gaf.modes.shape[2]
    rows = [f"mode{i + 1:02d}" for i in range(nf)] + ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
    k = gaf.k
    ds = xr.Dataset(
        {
            "gust_tabulated_re": (("k", "row"), gaf.gust.real), "gust_tabulated_im": (("k", "row"), gaf.gust.imag),
            "gust_fitted_re": (("k", "row"), fit.gust.evaluate(k).real),
            "gust_fitted_im": (("k", "row"), fit.gust.evaluate(k).imag),
            "flaps_tabulated_re": (("k", "row", "flap"), gaf.flaps.real),
            "flaps_tabulated_im": (("k", "row", "flap"), gaf.flaps.imag),
            "flaps_fitted_re": (("k", "row", "flap"), fit.flaps.evaluate(k).real),
            "flaps_fitted_im": (("k", "row", "flap"), fit.flaps.evaluate(k).imag),
            "rel_error_modes": ("k", np.asarray(fit.errors["modes"]["per_k"])),
            "rel_error_flaps": ("k", np.asarray(fit.errors["flaps"]["per_k"])),
            "rel_error_gust": ("k", np.asarray(fit.errors["gust"]["per_k"])),
            "lag_poles": ("lag", fit.modes.poles),
        },
        coords={"k": k, "row": rows, "flap": ["flap1", "flap2", "flap3", "flap4"]},
        attrs={**provenance, "description": "generalised aerodynamic forces per unit dynamic pressure: DLM table vs RFA",
               "max_rel_error": fit.errors["max_rel_error"]},
    )
    ds["k"].attrs.update(description="reduced frequency omega c_ref / (2 U)", units="1")
    for name in ds.data_vars:   # per unit dynamic pressure, in the model's generalised units; errors are ratios
        ds[name].attrs.setdefault("units", "1")
        if "_re" in name or "_im" in name:
            ds[name].attrs["comment"] = "per unit dynamic pressure, in the generalised units of the modal model"
    return ds


def _stability_dataset(st, provenance) -> xr.Dataset:
    return xr.Dataset(
        {
            "root_real": (("airspeed", "mode"), st.roots.real, {"units": "1/s"}),
            "root_imag": (("airspeed", "mode"), st.roots.imag, {"units": "rad/s"}),
            "damping": (("airspeed", "mode"), st.damping, {"units": "1", "description": "-Re/|root|"}),
            "frequency": (("airspeed", "mode"), st.frequency_hz, {"units": "Hz"}),
            "max_real_root": ("airspeed", st.max_real_root, {"units": "1/s"}),
            "outside_aero_table": (("airspeed", "mode"), st.outside_table.astype(np.int8),
                                   {"description": "1 where the reduced frequency exceeds the aerodynamic table",
                                    "units": "1"}),
        },
        coords={"airspeed": ("airspeed", st.airspeeds, {"units": "m/s"}), "mode": np.arange(1, st.roots.shape[1] + 1)},
        attrs={**provenance, "flutter_speed_ms": st.flutter_speed if st.flutter_speed is not None else "none",
               "flutter_status": st.flutter_status,
               "divergence_speed_ms": st.divergence_speed if st.divergence_speed is not None else "none",
               "divergence_status": st.divergence_status, "damping_tolerance": st.damping_tolerance,
               "status_meaning": "none_in_range: stable over the analysed range; found: onset inside it; "
                                 "at_or_below_first_airspeed: unstable from the first airspeed on; "
                                 "only_outside_aero_table: unstable only where k exceeds the aerodynamic table; "
                                 "not_analysed: no root inside the table"},
    )


def main() -> None:
    metrics = stage_main("assemble", lambda: run(load_params()))
    f_ref = metrics["reference_frequency_hz"]
    log.info("first bending %.2f Hz; WRBM p2p at %g Hz: 1 gen %.1f N m, 2 gen %.1f N m; %d states %s",
             metrics["first_bending_hz"], f_ref, metrics[keys.wrbm_p2p("open", f_ref, 1)],
             metrics[keys.wrbm_p2p("open", f_ref, 2)], metrics["n_states"], metrics["state_breakdown"])


if __name__ == "__main__":
    main()
