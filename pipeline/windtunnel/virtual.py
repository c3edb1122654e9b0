"""Stage ``windtunnel``: a virtual wind tunnel that records a synthetic test campaign in the measured-data format.

The tunnel is the nonlinear verification plant (:func:`pipeline.sim.engine.simulate` with the
actuator and sensor blocks of Table 1) built on a *perturbed* ASE model (:mod:`pipeline.windtunnel.truth`:
stiffness, damping, spanwise gust field), driven by gust generators whose amplitude falls with frequency and
scatters from run to run, with the exported policies in the loop, and recorded by a data-acquisition system with
its own sample rate and noise. The test matrix is the paper's (Sec. 4.3-4.4):

- harmonic sweeps with one and two gust generators, GLA off and on, two repeats per frequency and three in the
  first-bending band (Figs. 12, 13);
- one run at the reference frequency (first bending; 8.6 Hz for the demonstrator) with two generators in which the four policies are switched on one after the other
  (flap4 -> flaps34 -> flaps234 -> flaps1234) between GLA-off phases (Fig. 14);
- one run at the reference frequency with one generator, GLA on, the Flap-4 rate limit cut to 400 deg/s mid-run (Fig. 15).

Every file says ``source = synthetic`` and lists the perturbations it applied.

Run: ``python -m pipeline.windtunnel.virtual`` (reads ``params.yaml``; writes ``<paths.campaign>/campaign.nc``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from pipeline.io.ase_model import ASEModel, FLAP_NAMES, ROOT_LOAD_NAMES
from pipeline.io.headline import summary_file, write_metrics
from pipeline.model.responses import reference_frequency, with_frequency
from pipeline.settings import ActuatorsConfig, GustConfig, WindtunnelConfig, group
from pipeline.settings.comparison import TunnelSweepConfig
from pipeline.settings.windtunnel import SweepConfig
from pipeline.windtunnel.campaign import (ACCELERATION_NAMES, FLAP_COMMAND_NAMES, NO_CONTROLLER, CampaignRun,
                                          RunMeta)
from pipeline.progress import logger

# the stages' one log format (pipeline.progress): a bare module logger has no handler, so its lines were lost
log = logger("windtunnel")

RECORDED_OUTPUTS = ROOT_LOAD_NAMES + ACCELERATION_NAMES + FLAP_NAMES
CAMPAIGN_FILE = "campaign.nc"


# ---- the test matrix ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlannedRun:
    """One run of the test matrix. ``phases``: ``(t_start_s, controller label)`` pairs, in time order."""

    run_id: str
    kind: str
    generators: int
    frequency_hz: float
    repeat: int
    duration_s: float
    phases: tuple[tuple[float, str], ...]
    rate_limit: tuple[float, str, float] | None = None  # (t_s, flap, rate limit [rad/s])

    @property
    def controller(self) -> str:
        """Label stored in the file: ``none``, the run's controller, or the active ones in order joined by ``>``
        (the ``schedule`` attribute then gives the switching times)."""
        active = [label for label in dict.fromkeys(lbl for _, lbl in self.phases) if label != NO_CONTROLLER]
        return ">".join(active) if active else NO_CONTROLLER


def sweep_runs(sweep: SweepConfig | TunnelSweepConfig, label: str, generators: int,
               reference_hz: float | None = None) -> list[PlannedRun]:
    """Harmonic sweep runs of one controller (``label``, or ``none`` for GLA off) with ``generators`` running.

    ``sweep``: a typed sweep group (``windtunnel.sweep`` or ``controllers.tunnel``): ``frequencies_hz``,
    ``repeats``, ``resonance_band_hz``, ``resonance_repeats`` (repeats inside the band) and ``record_s``;
    ``reference_hz`` [Hz], when given, is added to the frequencies (the metrics' test point). Runs in ascending
    frequency, then repeat order.
    """
    band_lo, band_hi = sweep.resonance_band_hz
    frequencies = (sorted(float(f) for f in sweep.frequencies_hz) if reference_hz is None
                   else with_frequency(sweep.frequencies_hz, reference_hz))
    runs: list[PlannedRun] = []
    for f in frequencies:
        repeats = sweep.resonance_repeats if band_lo <= f <= band_hi else sweep.repeats
        for r in range(1, repeats + 1):
            runs.append(PlannedRun(
                run_id=f"sweep_{generators}gen_{label}_{f:05.2f}hz_r{r}".replace(".", "p"),
                kind="harmonic", generators=int(generators), frequency_hz=float(f), repeat=r,
                duration_s=float(sweep.record_s), phases=((0.0, label),)))
    return runs


def build_test_matrix(wt_cfg: WindtunnelConfig, reference_hz: float) -> list[PlannedRun]:
    """The runs of the campaign, from the typed ``windtunnel`` group (:class:`~pipeline.settings.WindtunnelConfig`:
    phases in time order from 0 inside the record, the injection inside it, checked by the schema);
    ``reference_hz`` [Hz] is the run's reference frequency: always in the sweeps, and the frequency of the
    scheduled runs whose ``frequency_hz`` is null."""
    wt = group(wt_cfg, WindtunnelConfig, "windtunnel")
    sweep = wt.sweep
    runs: list[PlannedRun] = []
    for generators in sweep.generators:
        for label in (NO_CONTROLLER, sweep.controller):
            runs += sweep_runs(sweep, label, generators, reference_hz)

    def frequency(configured) -> float:
        return float(reference_hz) if configured is None else float(configured)

    seq = wt.sequential
    runs.append(PlannedRun(
        run_id="sequential_activation", kind="sequential_activation", generators=int(seq.generators),
        frequency_hz=frequency(seq.frequency_hz), repeat=1, duration_s=float(seq.record_s),
        phases=tuple((float(t), str(label)) for t, label in seq.phases)))
    rl = wt.rate_limit
    runs.append(PlannedRun(
        run_id="rate_limit_injection", kind="rate_limit", generators=int(rl.generators),
        frequency_hz=frequency(rl.frequency_hz), repeat=1, duration_s=float(rl.record_s),
        phases=tuple((float(t), str(label)) for t, label in rl.phases),
        rate_limit=(float(rl.injection_s), str(rl.flap), math.radians(rl.rate_limit_degs))))
    return runs


def planned_run_from_meta(run_id: str, meta: RunMeta, duration_s: float) -> PlannedRun:
    """The plan that reproduces a recorded run (its controller phases and rate-limit events) in simulation."""
    phases = tuple((float(e["t_s"]), str(e["controller"])) for e in meta.schedule if "controller" in e)
    if not phases:
        if ">" in meta.controller:
            raise ValueError(f"run {run_id}: controller {meta.controller!r} switches but has no schedule")
        phases = ((0.0, meta.controller),)
    events = [e for e in meta.schedule if e.get("event") == "rate_limit"]
    rate_limit = None
    if events:
        e = events[0]
        rate_limit = (float(e["t_s"]), str(e["flap"]), math.radians(float(e["rate_limit_degs"])))
    return PlannedRun(run_id=run_id, kind=meta.kind, generators=meta.generators, frequency_hz=meta.frequency_hz,
                      repeat=meta.repeat, duration_s=float(duration_s), phases=phases, rate_limit=rate_limit)


# ---- gusts, scatter and data acquisition -------------------------------------------------------------------
@dataclass(frozen=True)
class GustGenerators:
    """Gust-angle amplitude [rad] per generator count at the reference frequency, and its frequency law."""

    amplitude_rad: Mapping[int, float]
    reference_hz: float
    frequency_exponent: float
    run_scatter: float  # 1-sigma relative amplitude scatter from run to run
    onset_s: float  # cosine ramp of the generators' start-up

    def amplitude(self, generators: int, frequency_hz: float) -> float:
        from pipeline.windtunnel.truth import generator_amplitude

        return float(generator_amplitude(self.amplitude_rad[generators], frequency_hz, self.reference_hz,
                                         self.frequency_exponent))

    def probe_angle(self, run: PlannedRun, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Gust angle [rad] at the gust probe for one run (random amplitude scatter and phase), (n_t,)."""
        amplitude = self.amplitude(run.generators, run.frequency_hz) * (1.0 + self.run_scatter * rng.standard_normal())
        phase = rng.uniform(0.0, 2 * np.pi)
        ramp = np.clip(t / self.onset_s, 0.0, 1.0) if self.onset_s > 0 else np.ones_like(t)
        ramp = 0.5 - 0.5 * np.cos(np.pi * ramp)
        return amplitude * ramp * np.sin(2 * np.pi * run.frequency_hz * t + phase)


@dataclass(frozen=True)
class DataAcquisition:
    """Sampling and additive Gaussian noise of the recording system (1 sigma, SI units per signal family).

    Flap commands are digital values logged from the real-time computer and carry no measurement noise.
    """

    sample_rate_hz: float
    noise: Mapping[str, float]  # keys: force, moment, acceleration, flap, gust

    def noise_std(self, name: str) -> float:
        if name in ROOT_LOAD_NAMES:
            return self.noise["force" if name.startswith("F") else "moment"]
        if name.startswith("acc_"):
            return self.noise["acceleration"]
        if name == "gust_angle":
            return self.noise["gust"]
        if name.endswith("_cmd"):
            return 0.0
        return self.noise["flap"]

    def record(self, plant_dt: float, signals: Mapping[str, np.ndarray], rng: np.random.Generator):
        """Sample plant-rate histories (n_t,) at the DAQ rate and add noise: ``(time, signals)``."""
        step = plant_dt * self.sample_rate_hz
        every = int(round(1.0 / step))
        if every < 1 or abs(1.0 / step - every) > 1e-9:
            raise ValueError(f"DAQ rate {self.sample_rate_hz} Hz must divide the plant rate {1 / plant_dt:g} Hz")
        recorded = {}
        for name, values in signals.items():
            sampled = np.asarray(values)[::every]
            recorded[name] = sampled + self.noise_std(name) * rng.standard_normal(sampled.shape)
        n = len(next(iter(recorded.values())))
        return np.arange(n) / self.sample_rate_hz, recorded


# ---- running the matrix ---------------------------------------------------------------------------------------
ActuatorFactory = Callable[[int], object]
"""``factory(n_runs)`` -> an actuator bank for ``n_runs`` parallel runs and all four flaps."""
SensorFactory = Callable[[int, int], object]
"""``factory(n_runs, n_sensors)`` -> a sensor bank for the accelerometers the batch's controllers observe."""


def run_campaign(truth_model: ASEModel, controllers: Mapping[str, object], plan: Sequence[PlannedRun],
                 gusts: GustGenerators, daq: DataAcquisition, airspeed_ms: float, rng: np.random.Generator,
                 make_actuators: ActuatorFactory | None = None, make_sensors: SensorFactory | None = None,
                 ) -> list[CampaignRun]:
    """Simulate every planned run on ``truth_model`` and record it like the DAQ would.

    ``controllers`` maps the labels of the plan (e.g. ``flap4``) to :class:`Controller` objects. Runs with the
    same settings except frequency and repeat are simulated as one batch. Without factories the actuators are
    the model's linear ones and the sensors ideal.
    """
    from pipeline.sim.engine import OFF, measured_accelerometers, rate_limit_event, simulate

    batches: dict[tuple, list[PlannedRun]] = {}
    for run in plan:
        key = (run.phases, run.rate_limit, run.duration_s)
        batches.setdefault(key, []).append(run)
    recorded: dict[str, CampaignRun] = {}
    dt = truth_model.dt
    for (phases, rate_limit, duration), runs in batches.items():
        n_t = int(round(duration / dt))
        t = np.arange(n_t) * dt
        probe = np.stack([gusts.probe_angle(run, t, rng) for run in runs])
        labels = [label for label in dict.fromkeys(lbl for _, lbl in phases) if label != NO_CONTROLLER]
        missing = [label for label in labels if label not in controllers]
        if missing:
            raise KeyError(f"no controller for {missing}; have {sorted(controllers)}")
        schedule = np.full(n_t, OFF, dtype=int)
        for start, label in phases:
            schedule[t >= start - 1e-12] = OFF if label == NO_CONTROLLER else labels.index(label)
        events = [rate_limit_event(*rate_limit)] if rate_limit else []
        active = [controllers[label] for label in labels]
        actuators = make_actuators(len(runs)) if make_actuators else None
        sensors = (make_sensors(len(runs), len(measured_accelerometers(active)))
                   if make_sensors and active else None)
        result = simulate(truth_model, active or None, probe,
                          outputs=RECORDED_OUTPUTS, actuators=actuators, sensors=sensors,
                          schedule=schedule if labels else None, actuator_events=events)
        for i, run in enumerate(runs):
            plant_signals = {name: result.outputs[i, k] for k, name in enumerate(RECORDED_OUTPUTS)}
            plant_signals.update({cmd: result.flap_commands[i, j] for j, cmd in enumerate(FLAP_COMMAND_NAMES)})
            plant_signals["gust_angle"] = probe[i]
            time, signals = daq.record(dt, plant_signals, rng)
            recorded[run.run_id] = CampaignRun(run_id=run.run_id, meta=_run_meta(run, daq, airspeed_ms),
                                               time=time, signals=signals)
        log.info("simulated %d runs of %s", len(runs), [label for _, label in phases])
    return [recorded[run.run_id] for run in plan]


def _run_meta(run: PlannedRun, daq: DataAcquisition, airspeed_ms: float) -> RunMeta:
    schedule = [{"t_s": t, "controller": label} for t, label in run.phases] if len(run.phases) > 1 else []
    if run.rate_limit:
        t_s, flap, limit = run.rate_limit
        schedule.append({"t_s": t_s, "event": "rate_limit", "flap": flap, "rate_limit_degs": math.degrees(limit)})
        schedule.sort(key=lambda e: e["t_s"])
    return RunMeta(generators=run.generators, frequency_hz=run.frequency_hz, airspeed_ms=airspeed_ms,
                   controller=run.controller, repeat=run.repeat, sample_rate_hz=daq.sample_rate_hz,
                   source="synthetic", kind=run.kind, schedule=tuple(schedule))


def tunnel_generators_and_daq(wt_cfg: WindtunnelConfig, gust_cfg: GustConfig,
                              reference_hz: float) -> tuple[GustGenerators, DataAcquisition]:
    """The tunnel's gust generators (calibrated amplitudes of the typed ``gust`` group at ``reference_hz``,
    frequency law, run scatter, start-up ramp of ``windtunnel.truth.gust_field``) and its data acquisition
    (``windtunnel.daq``) from the typed ``windtunnel`` group."""
    wt = group(wt_cfg, WindtunnelConfig, "windtunnel")
    field = wt.truth.gust_field
    gusts = calibrated_generators(gust_cfg, field.frequency_exponent, field.run_scatter, field.onset_s,
                                  reference_hz)
    daq = DataAcquisition(sample_rate_hz=float(wt.daq.sample_rate_hz), noise=_daq_noise(wt))
    return gusts, daq


def _daq_noise(wt: WindtunnelConfig) -> dict[str, float]:
    """``windtunnel.daq.noise`` as ``{signal family: 1 sigma}`` (force, moment, acceleration, flap, gust)."""
    return {f.name: getattr(wt.daq.noise, f.name) for f in dataclasses.fields(wt.daq.noise)}


def calibrated_generators(gust_cfg: GustConfig, frequency_exponent: float, run_scatter: float,
                          onset_s: float, reference_hz: float) -> GustGenerators:
    """Gust generators with the calibrated amplitudes of the typed ``gust`` group (one and two generators),
    calibrated at ``reference_hz`` [Hz] (the run's reference frequency)."""
    gust = group(gust_cfg, GustConfig, "gust")
    return GustGenerators(amplitude_rad={1: math.radians(gust.one_generator_amplitude_deg),
                                         2: math.radians(gust.two_generator_amplitude_deg)},
                          reference_hz=float(reference_hz),
                          frequency_exponent=float(frequency_exponent), run_scatter=float(run_scatter),
                          onset_s=float(onset_s))


def nonlinear_block_factories(actuator_params, actuators_cfg: ActuatorsConfig, dt: float,
                              rng: np.random.Generator):
    """``(make_actuators, make_sensors)`` for :func:`run_campaign`: the banks of the
    :class:`~pipeline.sim.implementation.ImplementationPlant` with the actuator chain ``actuator_params`` and the
    accelerometer delay and noise of the typed ``actuators`` group, the noise drawn from ``rng``."""
    from pipeline.sim.implementation import ImplementationPlant

    actuators = group(actuators_cfg, ActuatorsConfig, "actuators")
    plant = ImplementationPlant(actuators=actuator_params, sensor_delay_s=actuators.sensor_delay_s,
                                sensor_noise_ms2=actuators.sensor_noise_ms2)

    def make_actuators(n_runs: int):
        return plant.actuator_bank(dt, n_runs, len(FLAP_NAMES))

    def make_sensors(n_runs: int, n_sensors: int):
        return plant.sensor_bank(dt, n_runs, n_sensors, rng)

    return make_actuators, make_sensors


# ---- the stage ------------------------------------------------------------------------------------------------
def build_truth_model(model: ASEModel, wt_cfg: WindtunnelConfig, raw_matrices: Path | None) -> tuple[ASEModel, dict]:
    """The perturbed plant (``windtunnel.truth`` of the typed ``windtunnel`` group) and the record of what was
    perturbed (stored in the campaign file)."""
    from pipeline.windtunnel.truth import (accelerometer_qdd_gain, perturb_structure, scale_gust_input,
                                           spanwise_gust_factor, wind_off_mode_frequencies)

    wt = group(wt_cfg, WindtunnelConfig, "windtunnel")
    structure = wt.truth.structure
    raw = _raw_structure(model, raw_matrices)
    gain = accelerometer_qdd_gain(model)
    if raw is None:
        omega, omega_source = wind_off_mode_frequencies(model), "model diagonal (aeroelastic)"
        loads_source = "nominal state-to-load map (no raw matrices)"
    else:
        omega, inertia_map = raw
        omega_source = f"{raw_matrices}:Kff"
        # Force summation (Eq. 15): loads = external - Rwr Mgg PHIgf qdd; the external part is unchanged.
        for k, name in enumerate(ROOT_LOAD_NAMES):
            gain[model.outputs.index(name)] = -inertia_map[k]
        loads_source = f"inertial force summation Rwr Mgg PHIgf from {raw_matrices}"
    perturbed = perturb_structure(model, structure.stiffness_scale, structure.damping_ratio_add, omega, gain)
    radius = float(np.max(np.abs(np.linalg.eigvals(perturbed.Ad))))
    if radius >= 1.0:
        raise ValueError(f"the perturbed tunnel plant is unstable (spectral radius of Ad {radius:.6f}); "
                         "check windtunnel.truth.structure and the model")
    field = wt.truth.gust_field
    kappa = spanwise_gust_factor(field.tip_ratio, field.profile_exponent)
    perturbed = scale_gust_input(perturbed, kappa)
    record = {
        "stiffness_scale": float(structure.stiffness_scale),
        "damping_ratio_add": float(structure.damping_ratio_add),
        "mode_frequencies_from": omega_source,
        "perturbed_load_recovery": loads_source,
        "spanwise_gust_profile": f"s(eta) = 1 - (1 - {field.tip_ratio}) eta^{field.profile_exponent}",
        "spanwise_gust_factor": kappa,
        "gust_amplitude_law": f"a(f) = a_ref (f_ref/f)^{field.frequency_exponent}",
        "gust_run_scatter_rel": float(field.run_scatter),
        "daq_sample_rate_hz": float(wt.daq.sample_rate_hz),
        "daq_noise": {k: float(v) for k, v in _daq_noise(wt).items()},
    }
    return perturbed, record


def _raw_structure(model: ASEModel, raw_matrices: Path | None):
    """``(omega (n_modes,), Rwr Mgg PHIgf (6, n_modes))`` from the raw matrices, or None when they are absent
    or do not belong to ``model`` (another mode count)."""
    if raw_matrices is None or not Path(raw_matrices).exists():
        return None
    from scipy.io import loadmat
    from scipy.sparse import issparse

    from pipeline.windtunnel.truth import structural_mode_states

    raw = loadmat(raw_matrices, variable_names=["Kff", "Rwr", "Mgg", "PHIgf"])
    if not all(k in raw for k in ("Kff", "Rwr", "Mgg", "PHIgf")):
        return None
    dense = {k: np.asarray(raw[k].toarray() if issparse(raw[k]) else raw[k], dtype=float)
             for k in ("Kff", "Rwr", "Mgg", "PHIgf")}
    omega = np.sqrt(np.clip(np.diag(dense["Kff"]), 0.0, None))
    if omega.size != structural_mode_states(model)[0].size:
        return None
    return omega, dense["Rwr"] @ dense["Mgg"] @ dense["PHIgf"]


def run(params_file: str | Path | None = None) -> None:
    """Run the stage with the composed parameters (``params.yaml`` by default): the campaign file and
    ``windtunnel.json`` appear together (:class:`~pipeline.io.stage.Stage`), wall time in ``timings/``.
    Errors propagate (:func:`main` turns them into one line and an exit status)."""
    from pipeline.config import load_params
    from pipeline.io.stage import Stage

    cfg = load_params() if params_file is None else load_params(params_file)
    metrics_file = Path(cfg.paths.metrics) / "windtunnel.json"
    with Stage("windtunnel", dirs=[cfg.paths.campaign], files=[metrics_file, summary_file(metrics_file)],
               timings_dir=Path(cfg.paths.metrics) / "timings") as stage:
        _run(cfg, stage, metrics_file)


def main(params_file: str | Path | None = None) -> None:
    """The entry point: :func:`run`, its errors as one line and an exit status."""
    from pipeline.io.stage import stage_main

    stage_main("windtunnel", lambda: run(params_file))

def _run(cfg, stage, metrics_file: Path) -> None:
    """The stage's work; every output goes through ``stage.out`` (see :func:`main`)."""
    from pipeline.config import config_hash
    from pipeline.io.ase_model import load_ase_model, model_path
    from pipeline.sim.actuators import ActuatorParams
    from pipeline.sim.controllers import load_controller
    from pipeline.windtunnel.campaign import write_campaign

    wt = cfg.windtunnel
    airspeed = float(cfg.flow.airspeed_ms)     # the tunnel runs at the design airspeed of the policies
    model = load_ase_model(model_path(cfg.paths.models, airspeed))
    reference_hz = reference_frequency(model, cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)
    truth, perturbations = build_truth_model(model, wt, Path(cfg.paths.raw_matrices))
    plan = build_test_matrix(wt, reference_hz)
    labels = sorted({label for run in plan for _, label in run.phases} - {NO_CONTROLLER})
    controllers = {label: load_controller(Path(cfg.paths.policies) / label / wt.policy_file) for label in labels}
    rng = np.random.default_rng(int(wt.seed))

    gusts, daq = tunnel_generators_and_daq(wt, cfg.gust, reference_hz)
    make_actuators, make_sensors = nonlinear_block_factories(ActuatorParams.from_config(cfg.actuators),
                                                             cfg.actuators, truth.dt, rng)

    runs = run_campaign(truth, controllers, plan, gusts, daq, airspeed, rng, make_actuators, make_sensors)
    out = Path(cfg.paths.campaign) / CAMPAIGN_FILE
    write_campaign(stage.out(out), runs, {
        "source": "synthetic", "campaign": "virtual wind tunnel (stage windtunnel)",
        "created_by": "pipeline.windtunnel.virtual", "config_hash": config_hash(wt),
        "training_model": str(model_path(cfg.paths.models, airspeed)), "perturbations": perturbations,
        "actuators": "nominal Table 1 blocks (conf/actuators)", "policies": {k: str(Path(cfg.paths.policies) / k)
                                                                              for k in labels},
    })
    log.info("wrote %s (%d runs)", out, len(runs))
    write_metrics(stage, metrics_file, {"runs": len(runs), "airspeed_ms": airspeed,
                                        "reference_frequency_hz": reference_hz, "controllers": labels})


if __name__ == "__main__":
    main()
