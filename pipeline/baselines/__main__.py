"""DVC stage ``baselines``: design the model-based baselines, check them on the linear models, write files.

Reads ``params.yaml`` (``baselines``, ``gust``, ``verify``, ``actuators``, ``paths``, ``mlflow``), the ASE
models at the check airspeeds and the identified actuator parameters; writes one controller file per
baseline (``data/baselines/<name>.npz``), ``metrics/summaries/baselines.json`` (design, linear checks, verification
scenarios on the nonlinear plant) and its headline ``metrics/baselines.json`` (:data:`pipeline.io.metric_keys.HEADLINE`), the linear
checks as tidy tables ``data/baselines/linear_checks.csv`` and ``margins.csv`` (:func:`linear_tables`), the figures
under ``plots/baselines/`` -- together or not at all (:class:`~pipeline.io.stage.Stage`; wall times in
``metrics/timings/baselines.json``) -- and one MLflow run per baseline
(tag ``stage=baselines``). Run: ``python -m pipeline.baselines [--no-mlflow] [--no-verification]``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, config_hash, load_params, run_context
from pipeline.baselines.comparison import comparison_verify_settings, run_verification_scenarios
from pipeline.baselines.design import design_all, settings_from_config
from pipeline.baselines.evaluation import (EVALUATION_COLUMNS, MARGIN_COLUMNS, attenuation_curve,
                                                   evaluate_controller, evaluation_rows, margin_rows)
from pipeline.baselines.figures import plot_chirp_attenuation, plot_reduction_bars
from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.model.responses import first_bending_frequency, reference_frequency
from pipeline.io.atomic import atomic_path, write_csv
from pipeline.io.headline import summary_file, write_metrics
from pipeline.io.stage import Stage, stage_main
from pipeline.sim.response import attenuation_db
from pipeline.progress import logger, progress


def design_checks(evaluations: list[dict], family: str, damper_cfg) -> dict:
    """Pass/fail of the issue's design checks: stable at every airspeed; damper margins at the design speed."""
    checks = {"stable_at_all_airspeeds": all(e["stable"] for e in evaluations)}
    if family == "damper":
        m = next(iter(evaluations[0]["margins_at_plant_input"].values()))
        gm = np.inf if m["gain_margin_db"] is None else m["gain_margin_db"]
        pm = np.inf if m["phase_margin_deg"] is None else m["phase_margin_deg"]
        checks["gain_margin_ok"] = bool(gm >= float(damper_cfg["min_gain_margin_db"]))
        checks["phase_margin_ok"] = bool(pm >= float(damper_cfg["min_phase_margin_deg"]))
    checks["passed"] = all(checks.values())
    return checks


def plot_attenuation(curves: dict[str, tuple], airspeed: float, target: Path) -> None:
    """Open- and closed-loop |WRBM / gust| of every baseline at one airspeed (PNG)."""
    from pipeline.plotting import pyplot, save_figure

    plt = pyplot()
    fig, (ax_mag, ax_ratio) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    f, open_loop, _ = next(iter(curves.values()))
    ax_mag.semilogy(f, open_loop, "k", lw=2, label="open loop")
    for name, (f, ol, cl) in curves.items():
        ax_mag.semilogy(f, cl, lw=1, label=name)
        ax_ratio.plot(f, attenuation_db(cl, ol), lw=1, label=name)
    ax_mag.set_ylabel("|WRBM / gust angle| [N m / rad]")
    ax_ratio.set_ylabel("closed / open [dB]")
    ax_ratio.set_xlabel("frequency [Hz]")
    ax_ratio.axhline(0, color="k", lw=0.5)
    ax_mag.set_title(f"Baselines on the linear model, {airspeed:g} m/s")
    ax_mag.legend(fontsize=7, ncol=2)
    for ax in (ax_mag, ax_ratio):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, target)


#: The full summary (design details, every check, every verification number) beside the controllers.
def linear_tables(entries: dict) -> dict[str, tuple[list[str], list[list]]]:
    """``{file name: (columns, rows)}`` of the baselines' linear checks (``entries``: the summary's or the
    headline's ``controllers``): ``linear_checks.csv``, one row per baseline and check airspeed
    (:data:`~pipeline.baselines.evaluation.EVALUATION_COLUMNS`), and ``margins.csv``, one row per
    baseline, airspeed and command channel (none from a headline, which has no margins)."""
    ident = ("family", "actuator_set")
    front = {name: [name, *(e.get(k) for k in ident)] for name, e in entries.items()}
    return {"linear_checks.csv": (["controller", *ident, *EVALUATION_COLUMNS],
                                  [front[n] + row for n, e in entries.items() for row in evaluation_rows(e["linear"])]),
            "margins.csv": (["controller", *ident, "airspeed_ms", "channel", *MARGIN_COLUMNS],
                            [front[n] + row for n, e in entries.items() for row in margin_rows(e["linear"])])}


def log_to_mlflow(cfg, entries: dict, controller_paths: dict[str, Path], timings: dict[str, dict]) -> None:
    """One MLflow run per baseline in the project's experiment, tagged ``stage=baselines``, all under one parent
    run of this stage execution (``baselines [<DVC experiment>]``); see :mod:`pipeline.control.tracking`."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    from pipeline.control import tracking

    run = run_context(cfg)
    with tracking.stage_run(run, "baselines", tags={"baselines": "true"}) as parent:
        for name, entry in entries.items():
            with tracking.stage_run(run, "baselines", (name,), actuator_set=entry["actuator_set"],
                                    tags={"baselines": "true", "family": entry["family"]},
                                    parent_run_id=parent.info.run_id):
                _log_baseline(mlflow, entry, controller_paths[name], timings[name]["design_wall_time_s"])


def _log_baseline(mlflow, entry: dict, controller_path: Path, design_wall_time_s: float) -> None:
    at_design = entry["linear"][0]
    mlflow.log_params({"family": entry["family"], "actuator_set": entry["actuator_set"],
                       "config_hash": entry["config_hash"]})
    metrics = {"design_wall_time_s": design_wall_time_s,
               "wrbm_reduction_pct_at_reference": at_design["wrbm_reduction_pct_at_reference"],
               "max_attenuation_db": at_design["max_attenuation_db"],
               "max_amplification_db": at_design["max_amplification_db"]}
    for e in entry["linear"]:
        metrics[keys.per_airspeed("stable", e["airspeed_ms"])] = float(e["stable"])
        metrics[keys.per_airspeed("wrbm_reduction_pct", e["airspeed_ms"])] = e["wrbm_reduction_pct_at_reference"]
    for key, value in entry.get("verification", {}).items():
        if isinstance(value, (int, float)) and value is not None:
            metrics[f"verify_{key}"] = float(value)
    mlflow.log_metrics(metrics)
    mlflow.log_artifact(str(controller_path))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--no-mlflow", action="store_true", help="skip MLflow logging")
    parser.add_argument("--no-verification", action="store_true",
                        help="skip the nonlinear verification scenarios (linear design checks only)")
    args = parser.parse_args(argv)
    entries = stage_main("baselines", lambda: run(load_params(), use_mlflow=not args.no_mlflow,
                                                  verification=not args.no_verification))
    for name, e in entries.items():
        red = ", ".join(f"{x['airspeed_ms']:g}: {x['wrbm_reduction_pct_at_reference']:.1f}%" for x in e["linear"])
        ver = e.get("verification", {})
        at_reference = {key.rsplit("_", 1)[-1]: value for key, value in ver.items()    # wrbm_reduction_pct_<f>hz_<g>gen
                        if keys.WRBM_KEY.match(key) and key.startswith("wrbm_reduction_pct_") and key.endswith("gen")}
        nonlinear = (f"  nonlinear 1gen {at_reference.get('1gen', float('nan')):.1f}% "
                     f"2gen {at_reference.get('2gen', float('nan')):.1f}%") if ver else ""
        print(f"{name:24s} checks {'pass' if e['checks']['passed'] else 'FAIL'}  WRBM reduction {red}{nonlinear}")


def run(cfg, use_mlflow: bool = True, verification: bool = True) -> dict:
    """Design, check and write every baseline; returns the ``controllers`` entries of the summary."""
    out_dir = REPO_ROOT / cfg.paths.baselines
    plots_dir = REPO_ROOT / cfg.paths.plots / "baselines"
    metrics_file = REPO_ROOT / cfg.paths.metrics / "baselines.json"
    with Stage("baselines", dirs=[out_dir, plots_dir],
               files=[metrics_file, summary_file(metrics_file)],
               timings_dir=REPO_ROOT / cfg.paths.metrics / "timings") as stage:
        return _run(cfg, stage, use_mlflow, verification, out_dir, plots_dir, metrics_file)


def _run(cfg, stage: Stage, use_mlflow: bool, verification: bool, out_dir: Path, plots_dir: Path,
         metrics_file: Path) -> dict:
    design_path = model_path(REPO_ROOT / cfg.paths.models, float(cfg.flow.airspeed_ms))
    reference_hz = reference_frequency(load_ase_model(design_path), cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)
    settings = settings_from_config(cfg.baselines, cfg.gust, float(cfg.flow.airspeed_ms), reference_hz)
    models = {v: load_ase_model(model_path(REPO_ROOT / cfg.paths.models, v)) for v in settings.check_airspeeds}
    design_model = models[settings.design_airspeed]
    first_mode = first_bending_frequency(design_model, settings.first_mode_band_hz)
    log = logger("baselines")
    log.info("designing the baselines at %g m/s", settings.design_airspeed)
    from pipeline.sim.implementation import build_verification_plant
    from pipeline.settings import ActuatorsConfig, FlowConfig, GustConfig, VerifyConfig, group

    flow, gust = group(cfg.flow, FlowConfig, "flow"), group(cfg.gust, GustConfig, "gust")
    verify, actuators = group(cfg.verify, VerifyConfig, "verify"), group(cfg.actuators, ActuatorsConfig, "actuators")
    identified = REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file)
    # the deployed loop: identified dead time, lag and scaling, sensor delay around every model
    loop_plant = build_verification_plant(verify, actuators, int(cfg.seed), identified)
    loops = {v: loop_plant.loop_model(m) for v, m in models.items()}
    baselines = design_all(settings, models, loops)

    chash = config_hash(cfg.baselines)
    entries, paths, timings = {}, {}, {}
    curves = {v: {} for v in settings.check_airspeeds}
    for b in progress(baselines, "linear checks and attenuation curves", "baselines"):
        linear = [evaluate_controller(b.controller, loops[v], settings, first_mode, cfg.gust)
                  for v in settings.check_airspeeds]
        entries[b.name] = {
            "family": b.family, "actuator_set": b.actuator_set, "config_hash": chash,
            "controller_file": f"{cfg.paths.baselines}/{b.name}.npz",
            "design": dict(b.design_info),
            "checks": design_checks(linear, b.family, settings.damper),
            "linear": linear,
        }
        for v in settings.check_airspeeds:
            curves[v][b.name] = attenuation_curve(b.controller, loops[v], settings)
        paths[b.name] = stage.out(out_dir) / f"{b.name}.npz"
        timings[b.name] = {"design_wall_time_s": round(b.design_wall_time_s, 4)}

    spectra = {}
    if verification:
        cmp_verify = comparison_verify_settings(verify, cfg.baselines.verification.harmonic_frequencies_hz)
        plant = build_verification_plant(cmp_verify, actuators, int(cfg.seed), identified)
        for b in progress(baselines, "nonlinear verification scenarios", "baselines"):
            scenarios_start = time.perf_counter()
            metrics, datasets = run_verification_scenarios(b.name, b.controller, models, plant, flow, gust,
                                                           cmp_verify, settings.reference_hz)
            entries[b.name]["verification"] = {"plant": plant.describe()["plant"],
                                               "actuator_source": plant.source, **metrics}
            timings[b.name]["verification_wall_time_s"] = round(time.perf_counter() - scenarios_start, 3)
            spectra[b.name] = datasets["airspeeds"]

    # Written into the stage's staging folders after every design and check has run; they replace the old
    # outputs together when the stage ends (a failure leaves the old outputs).
    plots = stage.out(plots_dir)
    for b in baselines:
        b.controller.save(paths[b.name])
    for v, c in curves.items():
        plot_attenuation(c, v, plots / f"wrbm_attenuation_{v:g}ms.png")
    plot_reduction_bars(entries, settings.reference_hz,
                        plots / f"wrbm_reduction_{keys.frequency_tag(settings.reference_hz)}.png")
    if spectra:
        plot_chirp_attenuation(spectra, plots / "chirp_attenuation_nonlinear.png")
    if use_mlflow:
        log_to_mlflow(cfg, entries, paths, timings)
    summary = {"first_mode_hz_design_airspeed": first_mode, "design_airspeed_ms": settings.design_airspeed,
               "reference_frequency_hz": settings.reference_hz, "controllers": entries}
    for name, (columns, rows) in linear_tables(entries).items():
        write_csv(stage.out(out_dir) / name, columns, rows)
    write_metrics(stage, metrics_file, summary)
    stage.record(controllers=timings)
    return entries


if __name__ == "__main__":
    main()
