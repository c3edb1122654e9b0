"""Stage ``compare``: simulation versus wind-tunnel experiment (paper Sec. 4.3-4.4, Figs. 12-15).

Reads a campaign file in the measured-data format (the synthetic one of stage ``windtunnel`` or a real one),
and simulates the *same* test points -- generator count, excitation frequency, controller, switching schedule,
rate-limit events -- on the verification plant: the nominal (training) ASE model at the campaign airspeed, the
nonlinear actuator blocks (identified parameters when the ``identify`` stage has written them, Table 1
otherwise), the accelerometer delay and noise, and the gust generators at their calibrated amplitude. Both sides
go through the same peak-to-peak processing. Simulating at the campaign's own test points (rather than reading a
fixed verification sweep) is what lets a real campaign with other frequencies be compared without changes.

Writes ``<paths.compare>/sweep.nc`` (test-point statistics, simulation, reductions), ``runs.nc`` (one value per
run, rejected runs listed), ``time_histories.nc`` (scheduled runs), figures under ``plots/compare/`` and
``metrics/compare.json``. Run: ``python -m pipeline.windtunnel.compare``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.io import metric_keys as keys
from pipeline.io.errors import InputError, MissingInputError
from pipeline.io.headline import summary_file, write_metrics
from pipeline.settings import CompareConfig, FlowConfig, GustConfig, PathsConfig, group
from pipeline.settings.windtunnel import PaperConfig
from pipeline.windtunnel.campaign import NO_CONTROLLER, Campaign, read_campaign
from pipeline.windtunnel.comparison import (CLOSED, OPEN, agreement, harmonic_run_values, phase_peak_to_peak,
                                            reduction_at, repeatability, sweep_statistics)
from pipeline.sim.peak_to_peak import reduction_pct, steady_peak_to_peak
from pipeline.windtunnel.virtual import (DataAcquisition, PlannedRun, calibrated_generators,
                                         nonlinear_block_factories, planned_run_from_meta, run_campaign)
from pipeline.progress import logger

# the stages' one log format (pipeline.progress): a bare module logger has no handler, so its lines were lost
log = logger("compare")


# ---- simulation of the campaign's test points -------------------------------------------------------------
def simulation_plan(campaign: Campaign) -> tuple[list[PlannedRun], dict[str, str]]:
    """One simulated run per harmonic test point and one per scheduled run.

    Returns the plan and the map from each campaign run id to the simulated run id that reproduces it.
    """
    plan: dict[str, PlannedRun] = {}
    sim_of: dict[str, str] = {}
    for run in campaign.runs:
        duration = float(run.time[-1] - run.time[0]) + 1.0 / run.meta.sample_rate_hz
        if run.meta.kind == "harmonic":
            key = f"sim_{run.meta.generators}gen_{run.meta.controller}_{run.meta.frequency_hz:.3f}hz"
        else:
            key = f"sim_{run.run_id}"
        planned = planned_run_from_meta(key, run.meta, duration)
        if key not in plan or plan[key].duration_s < duration:
            plan[key] = planned
        sim_of[run.run_id] = key
    return list(plan.values()), sim_of


def screen_runs(campaign: Campaign, cfg) -> Campaign:
    """The campaign without the runs the comparison cannot simulate, each reported in ``rejected``.

    A run is skipped (not the campaign aborted) when it is at another airspeed than ``flow.airspeed_ms`` (the
    airspeed of the training model the comparison simulates), has a gust-generator count other than the
    calibrated 1 or 2, or uses a controller without a policy ``compare.policy_file`` in ``paths.policies``
    (the typed ``flow``, ``compare`` and ``paths`` groups of ``cfg``). No run left is an error.
    """
    airspeed = float(group(cfg.flow, FlowConfig, "flow").airspeed_ms)
    policies, policy_file = Path(group(cfg.paths, PathsConfig, "paths").policies), _compare(cfg).policy_file
    calibrated = (1, 2)
    kept, rejected = [], list(campaign.rejected)
    for run in campaign.runs:
        source = f"{campaign.path}:/{run.run_id}"
        problem = None
        if not np.isclose(run.meta.airspeed_ms, airspeed, rtol=1e-3):
            problem = InputError(source, "airspeed_ms", f"the compared airspeed flow.airspeed_ms = {airspeed:g} m/s "
                                 "(the model the comparison simulates)", f"{run.meta.airspeed_ms:g}")
        elif run.meta.generators not in calibrated:
            problem = InputError(source, "generators", f"a calibrated gust-generator count {calibrated}",
                                 str(run.meta.generators))
        else:
            for label in _controller_labels(run):
                path = policies / label / policy_file
                if not path.exists():
                    problem = InputError(source, "controller", f"a controller with a policy ({path} missing)",
                                         repr(label))
                    break
        if problem is None:
            kept.append(run)
        else:
            log.warning("skipping run: %s", problem)
            rejected.append(problem)
    if not kept:
        raise InputError(campaign.path, "(runs)", "at least one run the comparison can simulate",
                         f"none of {len(campaign.runs) + len(campaign.rejected)}; first problem: "
                         f"{rejected[0] if rejected else 'no runs'}")
    return Campaign(path=campaign.path, attrs=campaign.attrs, runs=kept, rejected=rejected)


def _controller_labels(run) -> list[str]:
    labels = [str(e["controller"]) for e in run.meta.schedule if "controller" in e] or run.meta.controller.split(">")
    return sorted({label for label in labels if label != NO_CONTROLLER})


def _compare(cfg) -> CompareConfig:
    return group(cfg.compare, CompareConfig, "compare")


def simulate_campaign(campaign: Campaign, cfg, reference_hz: float) -> tuple[dict[str, object], dict]:
    """Simulated counterparts of the campaign runs on the verification plant: ``({sim id: CampaignRun}, info)``;
    the simulated gust generators are calibrated at ``reference_hz`` [Hz]. Reads the typed ``compare``,
    ``paths``, ``gust`` and ``actuators`` groups of ``cfg``."""
    from pipeline.sim.actuators import ActuatorParams
    from pipeline.sim.identified_file import read_identified_params
    from pipeline.sim.controllers import load_controller
    from pipeline.io.ase_model import load_ase_model, model_path

    cc, paths = _compare(cfg), group(cfg.paths, PathsConfig, "paths")
    airspeeds = {run.meta.airspeed_ms for run in campaign.runs}
    if len(airspeeds) != 1:
        raise InputError(campaign.path, "airspeed_ms", "one airspeed for the whole campaign", sorted(airspeeds))
    airspeed = airspeeds.pop()
    model_file = model_path(paths.models, airspeed)
    if not model_file.exists():
        raise InputError(campaign.path, "airspeed_ms", f"an airspeed with an ASE model ({model_file})", airspeed)
    model = load_ase_model(model_file)
    plan, _ = simulation_plan(campaign)
    labels = sorted({label for p in plan for _, label in p.phases} - {NO_CONTROLLER})
    controllers = {}
    for label in labels:
        path = Path(paths.policies) / label / cc.policy_file
        if not path.exists():
            raise MissingInputError(path, "(file)", f"the policy of controller '{label}' that campaign {campaign.path} names", "no such file")
        controllers[label] = load_controller(path)

    identified = Path(cc.identified_actuators)
    act_params = (read_identified_params(identified) if identified.exists()
                  else ActuatorParams.from_config(cfg.actuators))
    gusts = calibrated_generators(cfg.gust, frequency_exponent=0.0, run_scatter=0.0, onset_s=cc.gust_onset_s,
                                  reference_hz=reference_hz)
    daq = DataAcquisition(sample_rate_hz=1.0 / model.dt,
                          noise={k: 0.0 for k in ("force", "moment", "acceleration", "flap", "gust")})
    rng = np.random.default_rng(int(cc.seed))
    make_actuators, make_sensors = nonlinear_block_factories(act_params, cfg.actuators, model.dt, rng)

    sim_runs = run_campaign(model, controllers, plan, gusts, daq, airspeed, rng, make_actuators, make_sensors)
    info = {"model": str(model_file), "actuators": str(identified) if identified.exists() else "conf/actuators",
            "policies": {k: str(Path(paths.policies) / k / cc.policy_file) for k in labels}}
    return {r.run_id: r for r in sim_runs}, info


def simulated_sweep(stats: xr.Dataset, sim_runs: dict, transient_s: float) -> xr.DataArray:
    """Simulated peak-to-peak WRBM on the grid of ``stats`` (NaN where the campaign has no such test point)."""
    out = xr.full_like(stats.wrbm_p2p_mean, np.nan)
    for run in sim_runs.values():
        if run.meta.kind != "harmonic":
            continue
        loop = CLOSED if run.meta.gla_active else OPEN
        p2p = steady_peak_to_peak(run.signals["Mx"], run.meta.sample_rate_hz, run.meta.frequency_hz,
                                  transient_s=transient_s)
        f = stats.frequency.values[np.argmin(np.abs(stats.frequency.values - run.meta.frequency_hz))]
        out.loc[dict(generators=run.meta.generators, loop=loop, frequency=f)] = p2p
    out.attrs = {"units": "N m", "description": "simulated steady peak-to-peak WRBM (verification plant)"}
    return out


# ---- the stage ------------------------------------------------------------------------------------------------
def design_reference_frequency(cfg) -> float:
    """The run's reference frequency [Hz] from the design model (``flow.airspeed_ms``), as every stage has it
    (the typed ``flow``, ``gust`` and ``paths`` groups of ``cfg``)."""
    from pipeline.io.ase_model import load_ase_model, model_path
    from pipeline.model.responses import reference_frequency

    gust = group(cfg.gust, GustConfig, "gust")
    airspeed = float(group(cfg.flow, FlowConfig, "flow").airspeed_ms)
    path = model_path(group(cfg.paths, PathsConfig, "paths").models, airspeed)
    if not path.exists():
        raise MissingInputError(path, "(file)", "the ASE model at the design airspeed flow.airspeed_ms", "no such file")
    return reference_frequency(load_ase_model(path), gust.reference_frequency_hz,
                               gust.reference_frequency_resolution_hz)


def paper_values(cfg_paper: PaperConfig) -> dict:
    """The paper's published values (Sec. 4.3; the typed ``compare.paper`` group), kept apart from ours and
    labelled as the paper's."""
    paper = group(cfg_paper, PaperConfig, "compare.paper")
    out = {}
    for p, generators in ((paper.one_generator, 1), (paper.two_generators, 2)):
        out[generators] = {"frequency_hz": float(p.frequency_hz), "open_nm": float(p.open_nm),
                           "closed_nm": float(p.closed_nm), "reduction_pct": float(p.reduction_pct)}
    return out


def run(params_file: str | Path | None = None) -> dict:
    """Run the stage with the composed parameters (``params.yaml`` by default): the comparison data, figures
    and ``compare.json`` appear together (:class:`~pipeline.io.stage.Stage`), wall time in ``timings/``;
    returns the metrics. Errors propagate (:func:`main` turns them into one line and an exit status)."""
    from pipeline.config import load_params
    from pipeline.io.stage import Stage

    cfg = load_params() if params_file is None else load_params(params_file)
    plots, metrics_file = Path(cfg.paths.plots) / "compare", Path(cfg.paths.metrics) / "compare.json"
    with Stage("compare", dirs=[cfg.paths.compare, plots],
               files=[metrics_file, summary_file(metrics_file)],
               timings_dir=Path(cfg.paths.metrics) / "timings") as stage:
        return _run(cfg, stage, stage.out(plots), stage.out(cfg.paths.compare), metrics_file)


def main(params_file: str | Path | None = None) -> None:
    """The entry point: :func:`run`, its errors as one line and an exit status."""
    from pipeline.io.stage import stage_main

    stage_main("compare", lambda: run(params_file))    # the numbers are in metrics/compare.json, not the log

def _run(cfg, stage, plots: Path, out_dir: Path, metrics_file: Path) -> dict:
    """The stage's work; ``plots`` and ``out_dir`` are the staged output folders (see :func:`main`), which
    replace the old ones as a whole: an output of an earlier campaign that this one does not produce (no
    scheduled runs, no two-generator runs) cannot be shown as this campaign's."""
    from pipeline.config import config_hash
    from pipeline.io.atomic import write_netcdf
    from pipeline.windtunnel import figures

    cc = cfg.compare
    campaign = screen_runs(read_campaign(cc.campaign), cfg)
    for err in campaign.rejected:
        log.warning("rejected run: %s", err)
    source = str(campaign.attrs.get("source", "unknown"))
    values, problems = harmonic_run_values(campaign.runs, float(cc.transient_s))
    if not values:
        raise InputError(campaign.path, "(runs)", "harmonic runs with a steady part", "none")
    stats = sweep_statistics(values)
    f_ref = design_reference_frequency(cfg)
    sim_runs, sim_info = simulate_campaign(campaign, cfg, f_ref)
    sim = simulated_sweep(stats, sim_runs, float(cc.transient_s))
    band = tuple(cc.resonance_band_hz)
    paper = paper_values(cc.paper)

    sim_stats = xr.Dataset({"wrbm_p2p_mean": sim})
    metrics: dict = {"campaign": str(campaign.path), "campaign_source": source,
                     "n_runs": len(campaign.runs), "n_rejected": len(campaign.rejected),
                     "rejected_runs": [str(e) for e in campaign.rejected] + problems,
                     "reference_frequency_hz": f_ref}
    for generators in stats.generators.values:
        g = int(generators)
        exp_point = reduction_at(stats, g, f_ref)
        sim_point = reduction_at(sim_stats, g, f_ref)
        for side, point in (("exp", exp_point), ("sim", sim_point)):
            if point:
                metrics[keys.wrbm_reduction(f_ref, g, source=side)] = point["reduction_pct"]
                metrics[keys.wrbm_p2p("open", f_ref, g, source=side)] = point["open_nm"]
                metrics[keys.wrbm_p2p("closed", f_ref, g, source=side)] = point["closed_nm"]
    one, two = (metrics.get(keys.wrbm_reduction(f_ref, g, source="exp")) for g in (1, 2))
    if one is not None and two is not None:
        metrics["exp_reduction_lower_with_2gen"] = bool(two < one)
    fit = agreement(sim, stats.wrbm_p2p_mean, band)
    metrics["sim_exp_rms_error_nm"] = {OPEN: fit[f"rms_error_nm_{OPEN}"], CLOSED: fit[f"rms_error_nm_{CLOSED}"]}
    metrics["sim_exp_mean_abs_error_pct"] = {"resonance": fit["mean_abs_error_pct_resonance"],
                                             "off_resonance": fit["mean_abs_error_pct_off_resonance"]}
    metrics["repeatability"] = repeatability(stats)
    metrics["paper_published_values"] = {
        "note": "published in the paper (Sec. 4.3, Figs. 12-13); NOT produced by this pipeline",
        **{f"{g}gen": v for g, v in paper.items()}}

    # Scheduled runs (Figs. 14 and 15): per-phase amplitudes and time histories.
    _, sim_of = simulation_plan(campaign)
    scheduled = [run for run in campaign.runs if run.meta.kind != "harmonic"]
    phases = {run.run_id: phase_peak_to_peak(run) for run in scheduled}
    metrics["scheduled_runs"] = {rid: p for rid, p in phases.items()}
    for run in scheduled:
        if run.meta.kind == "rate_limit":
            metrics.update(_rate_limit_metrics(phases[run.run_id]))

    provenance = {"source": f"comparison of a {source} campaign with simulation", "campaign": str(campaign.path),
                  "config_hash": config_hash(cc), "created_by": "pipeline.windtunnel.compare",
                  "simulation": json.dumps(sim_info)}
    sweep = stats.assign(sim_wrbm_p2p=sim,
                         exp_reduction_pct=_reduction(stats.wrbm_p2p_mean),
                         sim_reduction_pct=_reduction(sim))
    sweep.attrs.update(provenance)
    write_netcdf(sweep, out_dir / "sweep.nc")
    write_netcdf(_runs_dataset(values, campaign, provenance), out_dir / "runs.nc")
    if scheduled:
        histories = _histories_dataset(scheduled, sim_runs, sim_of)
        histories.attrs.update(provenance)
        write_netcdf(histories, out_dir / "time_histories.nc")

    for generators in stats.generators.values:
        name = "fig12_sweep_1gen.png" if generators == 1 else f"fig13_sweep_{generators}gen.png"
        figures.sweep_figure(stats, sim, int(generators), paper.get(int(generators)), plots / name, source)
    for run in scheduled:
        if run.meta.kind == "sequential_activation":
            figures.time_history_figure(histories, run.run_id, phases[run.run_id], plots / "fig14_sequential.png",
                                        f"Sequential activation, {run.meta.frequency_hz:g} Hz, "
                                        f"{run.meta.generators} generators", ("flap1", "flap2", "flap3", "flap4"))
        elif run.meta.kind == "rate_limit":
            figures.time_history_figure(histories, run.run_id, phases[run.run_id], plots / "fig15_rate_limit.png",
                                        f"Rate-limit injection, {run.meta.frequency_hz:g} Hz, "
                                        f"{run.meta.generators} generator", ("flap4",), show_rate=True)
    write_metrics(stage, metrics_file, metrics)
    return metrics


def _reduction(p2p: xr.DataArray) -> xr.DataArray:
    out = reduction_pct(p2p.sel(loop=OPEN), p2p.sel(loop=CLOSED))
    out.attrs = {"units": "%", "description": "WRBM reduction, closed vs open loop"}
    return out


def _rate_limit_metrics(phases: list[dict]) -> dict:
    """WRBM with GLA off, GLA on, and GLA on after the rate-limit injection (first phase of each)."""
    off = next((p for p in phases if p["controller"] == NO_CONTROLLER), None)
    on = next((p for p in phases if p["controller"] != NO_CONTROLLER and not p["events"]), None)
    limited = next((p for p in phases if p["controller"] != NO_CONTROLLER and p["events"]), None)
    if not (off and on and limited):
        return {}
    return {"rate_limit_wrbm_p2p_nm": {"gla_off": off["Mx_p2p"], "gla_on": on["Mx_p2p"],
                                       "gla_on_rate_limited": limited["Mx_p2p"]},
            "rate_limit_wrbm_increase_pct": 100.0 * (limited["Mx_p2p"] / on["Mx_p2p"] - 1.0)}


def _runs_dataset(values, campaign: Campaign, provenance: dict) -> xr.Dataset:
    ds = xr.Dataset(
        {"wrbm_p2p": ("run", [v.wrbm_p2p for v in values], {"units": "N m"}),
         "generators": ("run", [v.generators for v in values]),
         "loop": ("run", [v.loop for v in values]),
         "controller": ("run", [v.controller for v in values]),
         "frequency_hz": ("run", [v.frequency_hz for v in values], {"units": "Hz"}),
         "repeat": ("run", [v.repeat for v in values])},
        coords={"run": [v.run_id for v in values]})
    ds.attrs.update(provenance)
    ds.attrs["rejected_runs"] = json.dumps([str(e) for e in campaign.rejected])
    return ds


def _histories_dataset(scheduled, sim_runs: dict, sim_of: dict) -> xr.Dataset:
    """Experiment and simulation histories of the scheduled runs on a common run axis (NaN-padded)."""
    signals = ("Mx", "flap1", "flap2", "flap3", "flap4")
    n_exp = max(len(r.time) for r in scheduled)
    n_sim = max(len(sim_runs[sim_of[r.run_id]].time) for r in scheduled)

    def padded(x, n):
        out = np.full(n, np.nan)
        out[:len(x)] = x
        return out

    data = {}
    for name in signals:
        unit = "N m" if name == "Mx" else "rad"
        data[f"exp_{name}"] = (("run", "time"), np.stack([padded(r.signals[name], n_exp) for r in scheduled]),
                               {"units": unit})
        data[f"sim_{name}"] = (("run", "sim_time"), np.stack(
            [padded(sim_runs[sim_of[r.run_id]].signals[name], n_sim) for r in scheduled]), {"units": unit})
    fs_exp = scheduled[0].meta.sample_rate_hz
    fs_sim = sim_runs[sim_of[scheduled[0].run_id]].meta.sample_rate_hz
    return xr.Dataset(data, coords={
        "run": [r.run_id for r in scheduled],
        "time": ("time", np.arange(n_exp) / fs_exp, {"units": "s"}),
        "sim_time": ("sim_time", np.arange(n_sim) / fs_sim, {"units": "s"}),
        "schedule": ("run", [json.dumps(list(r.meta.schedule)) for r in scheduled])})


if __name__ == "__main__":
    main()
