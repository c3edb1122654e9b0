"""Stage ``verify``: implementation-aware nonlinear verification of the trained policies (issue 5).

    python -m pipeline.verification.verify

Reads the ASE models at ``cfg.flow.airspeeds_ms`` (``${paths.models}/ase_<U>ms.nc``), the identified actuators
(``${paths.actuators}/${verify.identified_file}``, or Table 1 with ``verify.actuator_source=table1``) and the
exported policies (``${paths.policies}/<set>/${verify.policy_file}``); runs the scenarios of
:data:`SCENARIOS` (:mod:`pipeline.verification.scenarios`); writes one netCDF per scenario to ``${paths.verify}/``, the figures to
``${paths.plots}/verify/`` and the headline numbers to ``${paths.metrics}/verify.json``, all together or none
(:class:`~pipeline.io.stage.Stage`); the wall time per scenario and of the stage go to
``${paths.metrics}/timings/verify.json``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from omegaconf import OmegaConf
from threadpoolctl import threadpool_limits

from pipeline.config import config_hash, load_params
from pipeline.sim.controllers import load_controller
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.io.atomic import write_json, write_netcdf
from pipeline.io.errors import InputError
from pipeline.io.headline import headline, summary_file
from pipeline.io.provenance import CONFIG_ATTR, check_made_with
from pipeline.settings.model import models_made_with
from pipeline.io.stage import Stage, stage_main
from pipeline.verification import figures, scenarios
from pipeline.sim.implementation import ImplementationPlant, build_verification_plant
from pipeline.settings import ActuatorsConfig, FlowConfig, GustConfig, VerifyConfig, group

@dataclass(frozen=True)
class ScenarioEntry:
    """One verification scenario: its name (the dataset's ``scenario`` attribute), the netCDF it writes under
    ``${paths.verify}/``, the function of :mod:`pipeline.verification.scenarios` that runs it (``Scenario ->
    (dataset, metrics)``) and its figures ``(draw(dataset, path), file name)`` under ``${paths.plots}/verify/``.

    Adding a scenario: its function (scenarios.py), its figure (figures.py) and one entry below; the stage,
    its timings and its outputs follow from the entry."""

    name: str
    file: str
    run: Callable
    figures: tuple[tuple[Callable, str], ...]


def _airspeed_figure(ds, path):
    figures.attenuation_spectra(ds, "airspeed", path, "WRBM attenuation, fixed policy at off-design airspeeds",
                                " m/s")


def _chirp(s):
    ds, m, _spec, _ = scenarios.chirp_time_histories(s)
    return ds, m


SCENARIOS: tuple[ScenarioEntry, ...] = (
    ScenarioEntry("chirp", "chirp_time_histories.nc", _chirp,
                  ((figures.chirp_time_histories, "fig08_chirp_time_histories.png"),)),
    ScenarioEntry("one_minus_cos", "one_minus_cos.nc", scenarios.one_minus_cos_gusts,
                  ((figures.one_minus_cos, "fig09_one_minus_cos.png"),)),
    ScenarioEntry("airspeeds", "airspeed_spectra.nc", scenarios.airspeed_spectra,
                  ((_airspeed_figure, "fig10_airspeed_attenuation.png"),)),
    ScenarioEntry("actuator_sets", "actuator_sets.nc", scenarios.actuator_set_comparison,
                  ((figures.actuator_sets, "fig11_actuator_sets.png"),)),
    ScenarioEntry("harmonic", "harmonic_sweep.nc", scenarios.harmonic_sweep,
                  ((figures.harmonic_sweep, "fig12_13_harmonic_sweep.png"),)),
    ScenarioEntry("sequential", "sequential_activation.nc", scenarios.sequential_activation,
                  ((figures.sequential_activation, "fig14_sequential_activation.png"),)),
    ScenarioEntry("rate_limit", "rate_limit_injection.nc", scenarios.rate_limit_injection,
                  ((figures.rate_limit_injection, "fig15_rate_limit_injection.png"),)),
    ScenarioEntry("stability", "linearised_stability.nc", scenarios.linearised_stability,
                  ((figures.stability, "stability_poles_nyquist.png"),)),
    ScenarioEntry("limit_cycles", "limit_cycles.nc", scenarios.limit_cycles,
                  ((figures.limit_cycles, "limit_cycles.png"),)),
    ScenarioEntry("step_gust", "step_gust.nc", scenarios.step_gust, ((figures.step_gust, "step_gust.png"),)),
)
"""The verification scenarios in the order they run (the chirp first: its spectrum is the stage's headline)."""

SCENARIO_FILES = {entry.name: entry.file for entry in SCENARIOS}


def run_scenarios(s: scenarios.Scenario) -> tuple[dict, dict]:
    """Every scenario of :data:`SCENARIOS`: ``({name: dataset}, metrics)``; ``metrics["scenario_wall_s"]``
    holds the wall time per scenario (a timing, which :func:`main` moves to the timings file)."""
    from pipeline.progress import logger, progress

    datasets, metrics, timing = {}, {}, {}
    log = logger("verify")
    # a line per scenario (the stage runs for minutes on the shared cores; the analysis logs its own progress)

    def run_one(entry: ScenarioEntry) -> None:
        start = time.perf_counter()
        datasets[entry.name], m = entry.run(s)
        timing[entry.name] = round(time.perf_counter() - start, 3)
        metrics.update(m)

    first, *rest = SCENARIOS
    run_one(first)
    for entry in progress(rest, "scenarios after the chirp", "verify", every_s=0.0):
        log.info("scenario %s", entry.name)
        run_one(entry)
    metrics["reference_frequency_hz"] = s.reference_hz
    metrics["scenario_wall_s"] = timing
    return datasets, metrics


def provenance(cfg, plant: ImplementationPlant, policy_files: dict[str, str], model_files: list[str]) -> dict:
    """Dataset attributes shared by every scenario file."""
    hashed = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("verify", "actuators", "gust", "flow")}
    return {"source": "simulation: linear ASE model with nonlinear actuator and sensor blocks (verify stage)",
            "data_kind": "simulated",
            "config_hash": config_hash(hashed),
            "controllers": json.dumps(policy_files),
            "models": json.dumps(model_files),
            "plant": json.dumps(plant.describe(), default=_jsonable),
            "created_by": "pipeline.verification.verify"}


def _jsonable(value):
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def finite_or_none(metrics):
    """JSON has no inf/nan: replace them by None (null), recursively."""
    if isinstance(metrics, dict):
        return {k: finite_or_none(v) for k, v in metrics.items()}
    if isinstance(metrics, float) and not math.isfinite(metrics):
        return None
    return metrics


def write_outputs(datasets: dict, metrics: dict, attrs: dict, data_dir: Path, plots_dir: Path,
                  metrics_path: Path) -> None:
    """Write the scenario netCDFs (compressed), the figures and the metrics JSON, each atomically."""
    for name, ds in datasets.items():
        ds = ds.copy()
        ds.attrs = {**ds.attrs, **attrs, "scenario": name}
        for var in ds.data_vars:
            ds[var].encoding.update({"zlib": True, "complevel": 4})
        write_netcdf(ds, data_dir / SCENARIO_FILES[name])
    for entry in SCENARIOS:
        for draw, file in entry.figures:
            draw(datasets[entry.name], plots_dir / file)
    write_json(metrics_path, finite_or_none(metrics))


def load_inputs(cfg):
    """Models, policies and plant named by the config; every missing file raises :class:`InputError`."""
    models, model_files, envelope = {}, [], {}
    for u in group(cfg.flow, FlowConfig, "flow").assembled_airspeeds():
        path = model_path(cfg.paths.models, float(u))
        envelope[float(u)] = load_ase_model(path)
        check_made_with(str(path), envelope[float(u)].attrs.get(CONFIG_ATTR), models_made_with(cfg))
        model_files.append(str(path))
    models = {float(u): envelope[float(u)] for u in cfg.flow.airspeeds_ms}
    envelope = {float(u): envelope[float(u)] for u in cfg.flow.envelope_airspeeds_ms}
    if float(cfg.flow.airspeed_ms) not in models:
        raise InputError("flow.airspeeds_ms", "airspeeds_ms", f"to include the design airspeed {cfg.flow.airspeed_ms}",
                         str(list(cfg.flow.airspeeds_ms)))
    policies, policy_files = {}, {}
    for name in cfg.verify.actuator_sets:
        path = Path(cfg.paths.policies) / str(name) / str(cfg.verify.policy_file)
        policies[str(name)] = load_controller(path)
        policy_files[str(name)] = str(path)
    if str(cfg.verify.nominal_set) not in policies:
        raise InputError("verify.nominal_set", "nominal_set", f"one of {sorted(policies)}", cfg.verify.nominal_set)
    plant = build_verification_plant(group(cfg.verify, VerifyConfig, "verify"),
                                     group(cfg.actuators, ActuatorsConfig, "actuators"), int(cfg.seed),
                                     Path(cfg.paths.actuators) / str(cfg.verify.identified_file))
    return models, envelope, model_files, policies, policy_files, plant


def run(cfg) -> dict:
    """Run the stage for a composed config; returns the metrics written."""
    plots, metrics_file = Path(cfg.paths.plots) / "verify", Path(cfg.paths.metrics) / "verify.json"
    summary = summary_file(metrics_file)
    with Stage("verify", dirs=[cfg.paths.verify, plots], files=[metrics_file, summary],
               timings_dir=Path(cfg.paths.metrics) / "timings") as stage:
        models, envelope, model_files, policies, policy_files, plant = load_inputs(cfg)
        s = scenarios.Scenario(models=models, policies=policies, plant=plant,
                               nominal_set=str(cfg.verify.nominal_set), flow=group(cfg.flow, FlowConfig, "flow"),
                               gust=group(cfg.gust, GustConfig, "gust"),
                               verify=group(cfg.verify, VerifyConfig, "verify"), envelope_models=envelope)
        # One BLAS thread: the eigen-decompositions and small products here are many times slower with two
        # threads competing for a shared 2-core machine.
        with threadpool_limits(1):
            datasets, metrics = run_scenarios(s)
        stage.record(scenario_wall_s=metrics.pop("scenario_wall_s"))
        write_outputs(datasets, metrics, provenance(cfg, plant, policy_files, model_files),
                      stage.out(cfg.paths.verify), stage.out(plots), stage.out(summary))
        write_json(stage.out(metrics_file), headline(metrics_file.name, metrics))
    return metrics


def main() -> None:
    stage_main("verify", lambda: run(load_params()))


if __name__ == "__main__":
    main()
