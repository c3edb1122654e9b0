"""DVC stage ``controllers``: every controller -- SAC policies and baselines -- on the same scenarios, side by side.

Run: ``python -m pipeline.comparison [--no-mlflow]``.

Reads ``params.yaml`` (``controllers``; the scenario settings of ``verify``, ``gust``, ``flow``; ``actuators``;
the tunnel of ``windtunnel``; ``compare.transient_s`` through ``controllers.tunnel``; the linear-analysis grids of
``baselines``; ``seed``, ``paths``, ``mlflow``), the ASE models, the identified actuators, the raw matrices (the
tunnel's load recovery), the exported policies, and the baselines with ``metrics/baselines.json`` (their
list). Every controller goes through:

- the linearised loop checks at every airspeed (:mod:`.linear`: stability, margins);
- the verify stage's scenarios on the verification plant (:mod:`.simulations`: harmonic gust at 8.6 Hz with one
  and two generators on the nonlinear and the linear plant, the chirp at every airspeed, 1-cos gusts, calm air);
- the virtual wind tunnel's harmonic sweeps (:mod:`.tunnel`).

Writes, all together or none (:class:`~pipeline.io.stage.Stage`), ``metrics/summaries/controllers.json`` (one
entry per controller with every number, plus the figures written) and its headline ``metrics/controllers.json``
(:data:`pipeline.io.metric_keys.HEADLINE`), ``<controllers.data_dir>/table.nc`` (the table, ``controller`` dimension), ``chirp_spectra.nc``,
``one_minus_cos.nc``, ``tunnel_sweeps.nc`` (the data behind the overlays), the tidy tables
``per_airspeed.csv`` and ``margins.csv`` (one row per controller and airspeed, and channel; what ``dvc plots``
draws over airspeed, :func:`~pipeline.comparison.table.per_airspeed_table`), the figures under
``plots/controllers/`` and one MLflow run per controller in ``controllers.mlflow_experiment`` (tags ``kind``,
``family``, ``actuator_set``). Wall times (the stage and its parts) go to ``metrics/timings/controllers.json``;
each controller's design effort is named by ``design_source`` (a timings file and key) and read by the report.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from pipeline.comparison import figures
from pipeline.comparison.front import gain_sweep, sac_checkpoints
from pipeline.comparison.linear import LinearisedController, linear_checks
from pipeline.comparison.registry import ComparedController, compared_controllers
from pipeline.comparison.simulations import simulated_scenarios
from pipeline.comparison.table import comparison_table, margins_table, per_airspeed_table
from pipeline.comparison.tunnel import tunnel_from_config, tunnel_sweeps
from pipeline.config import REPO_ROOT, config_hash, load_params, run_context
from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.io.atomic import write_csv, write_json, write_netcdf
from pipeline.io.headline import summary_file, write_metrics
from pipeline.io.stage import Stage, stage_main
from pipeline.model.responses import first_bending_frequency, reference_frequency
from pipeline.progress import logger, progress
from pipeline.settings import (ActuatorsConfig, ControllersConfig, FlowConfig, GustConfig, PathsConfig, VerifyConfig,
                               WindtunnelConfig, group)
from pipeline.verification.verify import finite_or_none

FIGURES = {"chirp": "chirp_attenuation_{airspeed}ms.png", "reduction": "wrbm_reduction_by_scenario.png",
           "one_minus_cos": "one_minus_cos_wrbm.png", "tunnel": "tunnel_sweep.png",
           "front": "reduction_margin_front.png"}
FRONT_FILE = "front.json"
"""The reduction-margin front's points (gain sweeps and SAC checkpoints), beside its figure."""
DATA_FILES = {"table": "table.nc", "chirp": "chirp_spectra.nc", "one_minus_cos": "one_minus_cos.nc",
              "tunnel": "tunnel_sweeps.nc"}
#: The tidy per-airspeed tables (CSV, for ``dvc plots``) and the function that builds each from the summary.
TABLE_FILES = {"per_airspeed.csv": per_airspeed_table, "margins.csv": margins_table}


def controller_entry(c: ComparedController, root: Path, linear: dict, simulated: dict, tunnel: dict) -> dict:
    """The metrics entry of one controller (JSON-ready; non-finite numbers become null)."""
    file = Path(c.file)
    shown = file.relative_to(root) if file.is_absolute() and file.is_relative_to(root) else file
    entry = {"kind": c.kind, "family": c.family, "actuator_set": c.actuator_set, "flaps": list(c.flaps),
             "controller_file": str(shown), "design_effort": c.design_effort,
             "design_source": str(c.design_source).replace(f"{root}/", ""),
             "linearisation": linear["linearisation"], **linear["summary"], **simulated, **tunnel,
             "linear_analysis": linear["airspeeds"]}
    return finite_or_none(entry)


def _provenance(cfg, root: Path, controllers: list[ComparedController], perturbations: dict) -> dict:
    # Paths relative to the repository root: the outputs of two checkouts (same config and seed) are the same bytes.
    relative = f"{Path(root)}/"
    return {"source": "simulation: every controller on the verification plant and the virtual wind tunnel "
                      "(stage controllers)",
            "data_kind": "simulated", "created_by": "pipeline.comparison",
            "config_hash": config_hash({k: cfg[k] for k in ("controllers", "verify", "gust", "flow", "actuators",
                                                            "windtunnel")}),
            "seed": int(cfg.seed), "tunnel_seed": int(cfg.controllers.tunnel.seed),
            "controllers": json.dumps({c.name: str(c.file).replace(relative, "") for c in controllers}),
            "tunnel_perturbations": json.dumps(perturbations, default=str).replace(relative, "")}


def log_to_mlflow(cfg, root: Path, entries: dict, controllers: list[ComparedController]) -> None:
    """One run per controller in one experiment, so that the MLflow UI compares them column by column, under one
    parent run of this stage execution (``controllers [<DVC experiment>]``); see :mod:`pipeline.control.tracking`.
    The store is the project's (``root`` only locates the outputs: it is a temporary copy in ``--temp`` runs)."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    from pipeline.control import tracking

    experiment = str(cfg.controllers.mlflow_experiment)
    run = run_context(cfg)
    with tracking.stage_run(run, "controllers", experiment=experiment) as parent:
        for c in controllers:
            with tracking.stage_run(run, "controllers", (c.name,), actuator_set=c.actuator_set,
                                    tags={"kind": c.kind, "family": c.family}, parent_run_id=parent.info.run_id):
                _log_controller(mlflow, c, entries[c.name])


def _log_controller(mlflow, c: ComparedController, entry: dict) -> None:
    mlflow.log_params({"kind": c.kind, "family": c.family, "actuator_set": c.actuator_set,
                       "flaps": ",".join(c.flaps), "controller_file": entry["controller_file"],
                       "design_effort": c.design_effort, "linearisation": entry["linearisation"]})
    numbers = {}
    for key, value in entry.items():
        if isinstance(value, bool):
            numbers[key] = float(value)
        elif isinstance(value, (int, float)):
            numbers[key] = float(value)
        elif isinstance(value, dict):
            numbers.update({f"{key}_{k}": float(v) for k, v in value.items()
                            if isinstance(v, (int, float)) and not isinstance(v, bool)})
    mlflow.log_metrics(numbers)
    mlflow.log_artifact(c.file, artifact_path="controller")


def run_stage(cfg, root: Path = REPO_ROOT, use_mlflow: bool = True) -> dict:
    """Run every controller through every scenario and write the outputs; returns the summary written."""
    root = Path(root)
    data_dir, plots = root / cfg.controllers.data_dir, root / cfg.paths.plots / "controllers"
    metrics_file = root / cfg.paths.metrics / "controllers.json"
    with Stage("controllers", dirs=[data_dir, plots],
               files=[metrics_file, summary_file(metrics_file)],
               timings_dir=root / cfg.paths.metrics / "timings") as stage:
        return _run_stage(cfg, root, use_mlflow, stage, data_dir, plots, metrics_file)


def _run_stage(cfg, root: Path, use_mlflow: bool, stage: Stage, data_dir: Path, plots: Path,
               metrics_file: Path) -> dict:
    log = logger("controllers")
    flow, gust = group(cfg.flow, FlowConfig, "flow"), group(cfg.gust, GustConfig, "gust")
    verify, actuators = group(cfg.verify, VerifyConfig, "verify"), group(cfg.actuators, ActuatorsConfig, "actuators")
    compared = group(cfg.controllers, ControllersConfig, "controllers")
    windtunnel = group(cfg.windtunnel, WindtunnelConfig, "windtunnel")
    controllers = compared_controllers(compared, group(cfg.paths, PathsConfig, "paths"), root)
    loaded = {u: load_ase_model(model_path(root / cfg.paths.models, u)) for u in flow.assembled_airspeeds()}
    models = {float(u): loaded[float(u)] for u in flow.airspeeds_ms}
    envelope = {float(u): loaded[float(u)] for u in flow.envelope_airspeeds_ms}
    by_name = {c.name: c.controller for c in controllers}
    kinds = [c.kind for c in controllers]
    nominal = float(cfg.flow.airspeed_ms)
    reference_hz = reference_frequency(models[nominal], cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)

    from pipeline.baselines.design import settings_from_config
    from pipeline.sim.implementation import build_verification_plant

    identified = root / cfg.paths.actuators / str(cfg.verify.identified_file)

    def verification_plant():
        """A fresh verification plant (the ``make_plant`` of :func:`simulated_scenarios`)."""
        return build_verification_plant(verify, actuators, int(cfg.seed), identified)
    with threadpool_limits(1):  # small products: a second BLAS thread on a shared machine only slows them down
        with stage.timed("linear_checks_s"):
            settings = settings_from_config(cfg.baselines, cfg.gust, nominal, reference_hz)
            first_mode = first_bending_frequency(models[nominal], settings.first_mode_band_hz)
            # the deployed loop: every controller on the implementation loop over the envelope grid
            gate_plant = verification_plant()
            loops = {u: gate_plant.loop_model(m) for u, m in envelope.items()}
            linear = {c.name: linear_checks(c.controller, loops, settings, first_mode, cfg.gust,
                                            cfg.verify.stability)
                      for c in progress(controllers, "linearised-loop checks", "controllers")}

            front = reduction_margin_front(cfg, root, controllers, loops, nominal, reference_hz)

        with stage.timed("simulations_s"):
            log.info("verification scenarios of %d controllers", len(controllers))
            simulated, datasets = simulated_scenarios(by_name, models, verification_plant, flow, gust, verify,
                                                      compared.harmonic_frequencies_hz, envelope)

        with stage.timed("tunnel_s"):
            tunnel, perturbations = tunnel_from_config(windtunnel, gust, actuators, int(compared.tunnel.seed),
                                                       models[nominal], root / cfg.paths.raw_matrices, reference_hz)
            log.info("virtual-tunnel sweeps")
            tunnel_ds, tunnel_metrics = tunnel_sweeps(tunnel, by_name, compared.tunnel,
                                                      float(cfg.controllers.tunnel.transient_s), reference_hz)

    entries = {c.name: controller_entry(c, root, linear[c.name], simulated[c.name], tunnel_metrics[c.name])
               for c in controllers}
    gradient_keys = [keys.gradient_label(float(h)) for h in cfg.gust.one_minus_cos.gradients_m]
    table = comparison_table(entries, sorted(models), gradient_keys, reference_hz)
    attrs = _provenance(cfg, root, controllers, perturbations)
    outputs = {"table": table, "chirp": datasets["chirp"], "one_minus_cos": datasets["one_minus_cos"],
               "tunnel": tunnel_ds}
    for key, ds in outputs.items():
        ds = ds.copy()
        ds.attrs = {**ds.attrs, **attrs, "content": key}
        for var in ds.data_vars:
            ds[var].encoding.update({"zlib": True, "complevel": 4})
        write_netcdf(ds, stage.out(data_dir / DATA_FILES[key]))

    written = {key: plots / name.format(airspeed=f"{nominal:g}") for key, name in FIGURES.items()}
    figures.chirp_attenuation_overlay(datasets["chirp"], kinds, nominal, stage.out(written["chirp"]))
    figures.reduction_bars(table, stage.out(written["reduction"]))
    figures.one_minus_cos_overlay(datasets["one_minus_cos"], kinds,
                                  float(cfg.controllers.one_minus_cos_plot_gradient_m),
                                  stage.out(written["one_minus_cos"]))
    figures.tunnel_sweep_overlay(tunnel_ds, kinds, stage.out(written["tunnel"]))
    gates = cfg.train.selection.gates
    figures.reduction_margin_front(front["sweeps"], front["sac_checkpoints"],
                                   float(gates.phase_margin_deg_min or 45.0),
                                   float(gates.reduction_pct_1gen_min or 65.0), stage.out(written["front"]))
    write_json(stage.out(data_dir / FRONT_FILE), finite_or_none(front))
    if use_mlflow:
        with stage.timed("mlflow_s"):
            log_to_mlflow(cfg, root, entries, controllers)

    summary = {"reference_frequency_hz": reference_hz, "airspeeds_ms": sorted(models),
               "tunnel_airspeed_ms": nominal,
               "controllers": entries,
               "controller_order": [c.name for c in controllers],   # SAC first (the JSON keys come out sorted)
               "figures": sorted(str(p.relative_to(root / cfg.paths.plots)) for p in written.values()),
               "data_files": sorted([*(str(Path(cfg.controllers.data_dir) / f)
                                       for f in (*DATA_FILES.values(), *TABLE_FILES, FRONT_FILE)),
                                     str(summary_file(Path(cfg.paths.metrics) / metrics_file.name))])}
    write_tables(summary, stage.out(data_dir))
    write_metrics(stage, metrics_file, summary)
    return summary


def reduction_margin_front(cfg, root: Path, controllers, loops: dict, design_airspeed_ms: float,
                           reference_hz: float) -> dict:
    """The points of the reduction-margin front (:mod:`pipeline.comparison.front`) of the nominal set
    (``verify.nominal_set``): a gain sweep of every controller of that set on the implementation ``loops``, and
    the SAC training's checkpoints of every seed."""
    nominal_set = str(cfg.verify.nominal_set)
    freqs = np.geomspace(0.05, 0.5 / loops[design_airspeed_ms].dt, 2000)
    sweeps = {}
    for c in controllers:
        if c.actuator_set != nominal_set:
            continue
        linear = LinearisedController(c.controller, cfg.verify.stability)
        sweeps[c.name] = gain_sweep(linear.state_space(), linear.observation_names, linear.command_names, loops,
                                    design_airspeed_ms, reference_hz, freqs)
    history = root / cfg.paths.policies / nominal_set / "training_history.json"
    return {"actuator_set": nominal_set, "airspeeds_ms": sorted(loops), "sweeps": sweeps,
            "sac_checkpoints": sac_checkpoints(history, reference_hz)}


def write_tables(summary: dict, folder: Path) -> list[Path]:
    """Write the :data:`TABLE_FILES` of ``summary`` (the stage's, or a summary read back from JSON) into
    ``folder``; returns the paths written."""
    written = []
    for name, table in TABLE_FILES.items():
        columns, rows = table(summary)
        write_csv(folder / name, columns, rows)
        written.append(folder / name)
    return written


def print_table(summary: dict) -> None:
    """A short text version of the table on stdout."""
    f_ref = summary["reference_frequency_hz"]
    reduction = {case: keys.wrbm_reduction(f_ref, g, source=source, linear_plant=linear)
                 for case, (g, source, linear) in {"lin1": (1, None, True), "nl1": (1, None, False),
                                                   "nl2": (2, None, False), "wt1": (1, "tunnel", False),
                                                   "wt2": (2, "tunnel", False)}.items()}
    design, top = summary["tunnel_airspeed_ms"], max(summary["airspeeds_ms"])
    nominal = keys.per_airspeed("chirp_max_attenuation_db", design)
    fastest = keys.per_airspeed("chirp_max_amplification_db", top)
    print(f"{'controller':24s} {'kind':8s} {'lin1':>6s} {'nl1':>6s} {'nl2':>6s} {'wt1':>6s} {'wt2':>6s} "
          f"{'att' + f'{design:g}':>6s} {'amp' + f'{top:g}':>6s} {'stable':>6s}")

    def fmt(v, width=6):
        return f"{v:{width}.1f}" if isinstance(v, (int, float)) else f"{'-':>{width}s}"

    for name, e in summary["controllers"].items():
        print(f"{name:24s} {e['kind']:8s} "
              + " ".join(fmt(e.get(reduction[case])) for case in ("lin1", "nl1", "nl2", "wt1", "wt2"))
              + f" {fmt(e.get(nominal))} {fmt(e.get(fastest))} "
              f"{str(e['closed_loop_stable_all_airspeeds']):>6s}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--no-mlflow", action="store_true", help="skip MLflow logging")
    args = parser.parse_args(argv)
    print_table(stage_main("controllers", lambda: run_stage(load_params(), REPO_ROOT, use_mlflow=not args.no_mlflow)))


if __name__ == "__main__":
    main()
