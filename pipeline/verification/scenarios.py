"""The nine verification scenarios (issue 5; paper Figs. 8-15; 9: limit cycles, issue 20). Each returns ``(xarray.Dataset, metrics dict)``.

Every scenario runs open and closed loop in one batch on the same gust (so ratios are like for like) through a
:class:`~pipeline.sim.implementation.ImplementationPlant`. Datasets carry named dims, coordinates, ``units`` on
every variable and coordinate, and provenance attributes (added by the stage).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import xarray as xr

from pipeline.sim.controller import Controller
from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import ASEModel, FLAP_NAMES
from pipeline.model.responses import reference_frequency, with_frequency
from pipeline.sim import stability
from pipeline.sim.actuators import limit_or_inf
from pipeline.sim.engine import OFF, SimulationResult, rate_limit_event
from pipeline.sim.gusts import harmonic, linear_chirp, one_minus_cos
from pipeline.sim.response import (attenuation_db, chirp_attenuation_spectrum, harmonic_peak_to_peak,
                                   oscillation_statistics, peak_to_peak, reduction_pct, rms, rms_rate)
from pipeline.sim.implementation import ImplementationPlant
from pipeline.sim.peak_to_peak import interval_peak_to_peak, per_cycle_peak_to_peak
from pipeline.settings import FlowConfig, GustConfig, VerifyConfig, group
from pipeline.settings.verify import VerifyStabilityConfig

WRBM = "Mx"
FLAP_OUTPUTS = tuple(FLAP_NAMES)
LOOPS = ("open", "closed")


@dataclass
class Scenario:
    """What every scenario needs: models by airspeed, policies by actuator set, the plant, the settings.

    ``flow``, ``gust`` and ``verify`` are the typed groups (:class:`~pipeline.settings.FlowConfig`,
    :class:`~pipeline.settings.GustConfig`, :class:`~pipeline.settings.VerifyConfig`) the scenarios use, given
    by the stage module (or the training gates, :class:`pipeline.control.gates.GateEvaluator`)."""

    models: dict[float, ASEModel]
    policies: dict[str, Controller]
    plant: ImplementationPlant
    nominal_set: str
    flow: FlowConfig | None = None
    gust: GustConfig | None = None
    verify: VerifyConfig | None = None
    reference: float | None = None   # the reference frequency [Hz] when known (else from the nominal model)
    envelope_models: dict[float, ASEModel] | None = None   # the deployment checks' airspeed grid (default: models)
    _chirp_runs: SimulationResult | None = field(default=None, init=False, repr=False)
    _one_minus_cos: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        missing = [name for name in ("flow", "gust", "verify") if getattr(self, name) is None]
        if missing:
            raise TypeError(f"Scenario needs the typed settings {missing}")

    @property
    def envelope(self) -> dict[float, ASEModel]:
        """Models of the envelope grid (``flow.envelope_airspeeds_ms``) by airspeed [m/s]; the verification
        models where no grid was given."""
        return dict(self.envelope_models) if self.envelope_models else dict(self.models)

    @property
    def nominal_model(self) -> ASEModel:
        return self.models[float(self.flow.airspeed_ms)]

    @cached_property
    def reference_hz(self) -> float:
        """The reference test frequency [Hz] (first bending of the nominal model unless configured)."""
        if self.reference is not None:
            return float(self.reference)
        return reference_frequency(self.nominal_model, self.gust.reference_frequency_hz,
                                   self.gust.reference_frequency_resolution_hz)

    def frequency(self, configured_hz) -> float:
        """A scenario frequency [Hz] of the config: ``null`` is the reference frequency."""
        return self.reference_hz if configured_hz is None else float(configured_hz)

    @property
    def nominal_policy(self) -> Controller:
        return self.policies[self.nominal_set]

    def steps(self, duration_s: float) -> int:
        return int(round(duration_s / self.nominal_model.dt)) + 1

    def chirp(self) -> np.ndarray:
        c = self.gust.chirp
        return linear_chirp(self.steps(c.duration_s), self.nominal_model.dt, c.f0_hz, c.f1_hz, c.sweep_s,
                            np.radians(c.amplitude_deg))

    def chirp_band(self) -> tuple[float, float]:
        return tuple(float(f) for f in self.verify.chirp.band_hz)

    @property
    def min_coherence(self) -> float:
        """Coherence below which a chirp frequency does not count for the spectrum extremes."""
        return float(self.verify.chirp.min_coherence)

    def amplitude(self, generators: int) -> float:
        degrees = {1: self.gust.one_generator_amplitude_deg, 2: self.gust.two_generator_amplitude_deg}[generators]
        return float(np.radians(degrees))

    def chirp_runs(self, model: ASEModel) -> SimulationResult:
        """The chirp on ``model``, open loop (run 0) and every policy (run ``1 + i`` for the i-th entry of
        ``policies``), in one batch. Records WRBM, ``acc_5a`` and the four flap deflections."""
        gust = self.chirp()
        n_t = gust.size
        names = list(self.policies)
        sched = np.vstack([np.full((1, n_t), OFF)] + [np.full((1, n_t), i) for i in range(len(names))])
        return self.plant.simulate(model, [self.policies[n] for n in names], np.tile(gust, (len(names) + 1, 1)),
                                   outputs=(WRBM, "acc_5a") + FLAP_OUTPUTS, schedule=sched)

    def nominal_chirp_runs(self) -> SimulationResult:
        """:meth:`chirp_runs` on the nominal model, simulated once and shared by scenarios 1, 3 and 4."""
        if self._chirp_runs is None:
            self._chirp_runs = self.chirp_runs(self.nominal_model)
        return self._chirp_runs

    def nominal_chirp_open_closed(self) -> SimulationResult:
        """Runs (open loop, nominal policy) of :meth:`nominal_chirp_runs`."""
        return select_runs(self.nominal_chirp_runs(), [0, 1 + list(self.policies).index(self.nominal_set)])


def select_runs(result: SimulationResult, runs) -> SimulationResult:
    """The given runs (indices) of a batched simulation result."""
    runs = list(runs)
    return replace(result, outputs=result.outputs[runs], flap_commands=result.flap_commands[runs],
                   flap_inputs=result.flap_inputs[runs], observations=result.observations[runs])


def _open_closed(n_t: int) -> np.ndarray:
    """Per-run schedule for a batch (open, closed): run 0 open loop, run 1 the controller."""
    return np.stack([np.full(n_t, OFF), np.zeros(n_t, int)])


def _time_coord(n_t: int, dt: float):
    return ("time", np.arange(n_t) * dt, {"units": "s"})


def _var(dims, values, units, description):
    return (dims, np.asarray(values), {"units": units, "description": description})


def _spectrum(s: Scenario, gust, result, open_run=0, closed_run=1):
    y = result.output(WRBM)
    return chirp_attenuation_spectrum(gust, y[open_run], y[closed_run], result.time[1] - result.time[0],
                                      s.chirp_band(), segment_s=float(s.verify.chirp.segment_s))


def _coherence_vars(dims, spectra) -> dict:
    """Dataset variables of the open- and closed-loop gust -> WRBM coherence of a list of chirp spectra."""
    return {f"coherence_{loop}": _var(dims, np.stack([getattr(sp, f"coherence_{loop}") for sp in spectra]), "1",
                                      f"magnitude-squared coherence gust -> WRBM, {loop} loop")
            for loop in LOOPS}


# ---- 1. chirp time histories (Fig. 8) -----------------------------------------------------------------------
def chirp_time_histories(s: Scenario):
    gust = s.chirp()
    n_t = gust.size
    r = s.nominal_chirp_open_closed()
    deflection = np.stack([r.output(f) for f in FLAP_OUTPUTS], axis=1)
    ds = xr.Dataset(
        {"gust_angle": _var(("time",), gust, "rad", "gust angle alpha_G"),
         "wrbm": _var(("loop", "time"), r.output(WRBM), "N m", "wing-root bending moment Mx"),
         "acc_5a": _var(("loop", "time"), r.output("acc_5a"), "m/s^2", "vertical acceleration at sensor 5a (true)"),
         "flap_deflection": _var(("loop", "flap", "time"), deflection, "rad", "realised flap deflection"),
         "flap_command": _var(("loop", "flap", "time"), r.flap_commands, "rad", "policy flap command")},
        coords={"loop": ("loop", list(LOOPS), {"units": "1"}), "flap": ("flap", list(FLAP_NAMES), {"units": "1"}),
                "time": _time_coord(n_t, r.time[1])})
    spec = _spectrum(s, gust, r)
    ext = spec.extremes(min_coherence=s.min_coherence)
    j4 = FLAP_NAMES.index("flap4")
    # After the sweep the gust is calm: a sound closed loop decays to sensor-noise level within a second,
    # a loop caught in a limit cycle keeps the flaps (and the loads) moving.
    # The settling allowance is 1 s, or half the calm tail where a short record has less; no tail: NaN.
    sweep_s = float(s.gust.chirp.sweep_s)
    settle_s = min(1.0, 0.5 * max(float(r.time[-1]) - sweep_s, 0.0))
    calm = r.time >= sweep_s + settle_s
    residual_flap = float(np.degrees(rms(deflection[1][:, calm])).max()) if calm.any() else float("nan")
    residual_wrbm = float(rms(r.output(WRBM)[1][calm])) if calm.any() else float("nan")
    metrics = {"chirp_wrbm_p2p_open_nm": float(peak_to_peak(r.output(WRBM)[0])),
               "chirp_wrbm_p2p_closed_nm": float(peak_to_peak(r.output(WRBM)[1])),
               "chirp_flap4_max_abs_deg": float(np.degrees(np.abs(deflection[1, j4]).max())),
               "chirp_residual_flap_rms_deg": residual_flap,
               "chirp_residual_wrbm_rms_nm": residual_wrbm}
    return ds, metrics, spec, ext


# ---- 2. discrete 1-cos gusts (Fig. 9) -----------------------------------------------------------------------
def _one_minus_cos_batch(s: Scenario):
    """The 1-cos gusts of ``gust.one_minus_cos`` on the nominal model, open and closed loop in one batch
    (simulated once per scenario set): ``(gradients, gusts (n_H, n_t), result)``, runs ordered H0 open, H0
    closed, H1 open, ..."""
    if s._one_minus_cos is None:
        c = s.gust.one_minus_cos
        v = s.verify.one_minus_cos
        model = s.nominal_model
        gradients = [float(h) for h in c.gradients_m]
        n_t = s.steps(v.duration_s)
        gusts = np.stack([one_minus_cos(n_t, model.dt, model.airspeed, h, np.radians(c.amplitude_deg), v.start_s)
                          for h in gradients])
        batch = np.repeat(gusts, 2, axis=0)
        sched = np.tile(_open_closed(n_t), (len(gradients), 1))
        r = s.plant.simulate(model, s.nominal_policy, batch, outputs=(WRBM,) + FLAP_OUTPUTS, schedule=sched)
        s._one_minus_cos = (gradients, gusts, r)
    return s._one_minus_cos


def one_minus_cos_tails(s: Scenario) -> dict[float, np.ndarray]:
    """Per gust gradient H [m]: the closed loop's flap deflections (4, n_tail) [rad] from
    ``verify.limit_cycles.tail_settle_s`` after the gust has passed to the end of the record."""
    gradients, gusts, r = _one_minus_cos_batch(s)
    settle = float(s.verify.limit_cycles.tail_settle_s)
    tails = {}
    for i, h in enumerate(gradients):
        passed = r.time[np.flatnonzero(gusts[i] != 0.0)[-1]] if np.any(gusts[i] != 0.0) else 0.0
        after = r.time >= passed + settle
        if after.sum() > 10:
            tails[h] = np.stack([r.output(f)[2 * i + 1, after] for f in FLAP_OUTPUTS])
    return tails


def chirp_tail(s: Scenario, runs: SimulationResult, run: int) -> np.ndarray | None:
    """The flap deflections (4, n_tail) [rad] of run ``run`` of a chirp batch from
    ``verify.limit_cycles.tail_settle_s`` after the sweep to the end of the record; None without such a tail."""
    after = runs.time >= float(s.gust.chirp.sweep_s) + float(s.verify.limit_cycles.tail_settle_s)
    if after.sum() <= 10:
        return None
    return np.stack([runs.output(f)[run, after] for f in FLAP_OUTPUTS])


def tail_statistics(tails: dict, dt: float, high_pass_hz: float) -> dict[str, tuple[float, float]]:
    """Per labelled tail record (4, n) [rad] (None: no tail, skipped): the largest flap standard deviation and
    the largest RMS above ``high_pass_hz`` of its flaps, in degrees."""
    out = {}
    for label, record in tails.items():
        if record is None:
            continue
        stats = oscillation_statistics(record, dt, high_pass_hz)
        out[label] = (float(np.degrees(stats.std.max())), float(np.degrees(stats.high_frequency_rms.max())))
    return out


def one_minus_cos_gusts(s: Scenario):
    gradients, gusts, r = _one_minus_cos_batch(s)
    model = s.nominal_model
    n_t = gusts.shape[1]
    wrbm = r.output(WRBM).reshape(len(gradients), 2, n_t)
    flap4 = r.output("flap4").reshape(len(gradients), 2, n_t)
    p2p = peak_to_peak(wrbm)
    att = attenuation_db(p2p[:, 1], p2p[:, 0])
    ds = xr.Dataset(
        {"gust_angle": _var(("gradient", "time"), gusts, "rad", "gust angle alpha_G (Eq. 10)"),
         "wrbm": _var(("gradient", "loop", "time"), wrbm, "N m", "wing-root bending moment Mx"),
         "flap4_deflection": _var(("gradient", "loop", "time"), flap4, "rad", "realised Flap 4 deflection"),
         "wrbm_p2p": _var(("gradient", "loop"), p2p, "N m", "peak-to-peak WRBM over the record"),
         "wrbm_attenuation": _var(("gradient",), att, "dB", "20 log10 (closed / open) peak-to-peak WRBM")},
        coords={"gradient": ("gradient", gradients, {"units": "m", "description": "gust gradient H"}),
                "loop": ("loop", list(LOOPS), {"units": "1"}), "time": _time_coord(n_t, model.dt)})
    metrics = {"one_minus_cos_attenuation_db": {keys.gradient_label(h): float(a) for h, a in zip(gradients, att)}}
    return ds, metrics


# ---- 3. off-design airspeeds (Fig. 10) ----------------------------------------------------------------------
def airspeed_spectra(s: Scenario):
    gust = s.chirp()
    n_t = gust.size
    spectra, metrics = [], {}
    speeds = sorted(s.models)
    for u in speeds:
        if s.models[u] is s.nominal_model:
            r = s.nominal_chirp_open_closed()           # the same runs as scenario 1
        else:
            r = s.plant.simulate(s.models[u], s.nominal_policy, np.tile(gust, (2, 1)), outputs=(WRBM,),
                                 schedule=_open_closed(n_t))
        spec = _spectrum(s, gust, r)
        spectra.append(spec)
        for key, value in spec.extremes(min_coherence=s.min_coherence).items():
            metrics[keys.per_airspeed(f"chirp_{key}", u)] = value
    ds = xr.Dataset(
        {"wrbm_attenuation": _var(("airspeed", "frequency"), np.stack([sp.attenuation_db for sp in spectra]), "dB",
                                  "20 log10 |H_closed / H_open|, gust -> WRBM, H1 from the chirp"),
         **_coherence_vars(("airspeed", "frequency"), spectra)},
        coords={"airspeed": ("airspeed", speeds, {"units": "m/s"}),
                "frequency": ("frequency", spec.frequency_hz, {"units": "Hz"})},
        attrs={"min_coherence": s.min_coherence})
    return ds, metrics


# ---- 4. actuator sets (Fig. 11) -----------------------------------------------------------------------------
def _policy_chirp_statistics(s: Scenario, gust: np.ndarray, r: SimulationResult):
    """Per policy of a :meth:`Scenario.chirp_runs` batch: attenuation spectra (list, policy order), RMS realised
    flap deflection [deg] and RMS flap rate [deg/s] over the chirp, each (policy, flap)."""
    dt = r.time[1]
    deflection = np.stack([r.output(f) for f in FLAP_OUTPUTS], axis=1)[1:]   # (policy, flap, time)
    spectra = [chirp_attenuation_spectrum(gust, r.output(WRBM)[0], r.output(WRBM)[i + 1], dt, s.chirp_band(),
                                          segment_s=float(s.verify.chirp.segment_s))
               for i in range(len(s.policies))]
    return spectra, np.degrees(rms(deflection)), np.degrees(rms_rate(deflection, dt))


def actuator_set_comparison(s: Scenario):
    gust = s.chirp()
    sets = list(s.policies)
    spectra, rms_deflection, rms_flap_rate = _policy_chirp_statistics(s, gust, s.nominal_chirp_runs())
    ds = xr.Dataset(
        {"wrbm_attenuation": _var(("actuator_set", "frequency"), np.stack([sp.attenuation_db for sp in spectra]),
                                  "dB", "20 log10 |H_closed / H_open|, gust -> WRBM"),
         **_coherence_vars(("actuator_set", "frequency"), spectra),
         "rms_deflection": _var(("actuator_set", "flap"), rms_deflection, "degree",
                                "RMS realised flap deflection over the chirp"),
         "rms_rate": _var(("actuator_set", "flap"), rms_flap_rate, "degree/s", "RMS flap rate over the chirp")},
        coords={"actuator_set": ("actuator_set", sets, {"units": "1"}),
                "flap": ("flap", list(FLAP_NAMES), {"units": "1"}),
                "frequency": ("frequency", spectra[0].frequency_hz, {"units": "Hz"})},
        attrs={"min_coherence": s.min_coherence})
    metrics = {}
    f_high = float(s.verify.chirp.high_frequency_factor) * s.reference_hz
    band = s.chirp_band()
    for name, sp in zip(sets, spectra):
        ext = sp.extremes(min_coherence=s.min_coherence)
        for key in ("max_attenuation_db", "max_amplification_db", "max_amplification_raw_db"):
            metrics[keys.per_actuator_set(key, name)] = ext[key]
        # P6: the amplification above high_frequency_factor x the reference frequency (coherent, gated)
        high = sp.extremes(band_hz=(max(f_high, band[0]), band[1]), min_coherence=s.min_coherence)
        metrics[keys.per_actuator_set("max_amplification_high_frequency_db", name)] = high["max_amplification_db"]
    metrics["high_frequency_from_hz"] = f_high
    return ds, metrics


# ---- 3+4 for a set of controllers: every policy at every airspeed (side-by-side comparison) -----------------
def policy_chirp_spectra(s: Scenario):
    """Every policy of ``s`` on the training chirp at every model airspeed: open loop and all policies in one
    batch per airspeed (the nominal airspeed reuses :meth:`Scenario.nominal_chirp_runs`).

    Returns ``(dataset, metrics)``. Dataset dims: ``(controller, airspeed, frequency)`` for the attenuation
    spectra and the closed-loop coherence, ``(airspeed, frequency)`` for the open-loop coherence (one open loop
    per airspeed), ``(controller, airspeed, flap)`` for the RMS flap deflection [deg] and rate [deg/s].
    ``metrics[name]`` holds, per policy, ``chirp_max_attenuation_db_<U>ms`` and the other spectrum extremes of
    :meth:`AttenuationSpectrum.extremes` (coherence-gated as in scenario 3).
    """
    gust = s.chirp()
    names = list(s.policies)
    speeds = sorted(s.models)
    metrics: dict[str, dict] = {name: {} for name in names}
    spectra_by_speed, deflection, rate = [], [], []
    for u in speeds:
        model = s.models[u]
        r = s.nominal_chirp_runs() if model is s.nominal_model else s.chirp_runs(model)
        spectra, rms_deflection, rms_flap_rate = _policy_chirp_statistics(s, gust, r)
        spectra_by_speed.append(spectra)
        deflection.append(rms_deflection), rate.append(rms_flap_rate)
        for name, sp in zip(names, spectra):
            for key, value in sp.extremes(min_coherence=s.min_coherence).items():
                metrics[name][keys.per_airspeed(f"chirp_{key}", u)] = value

    def stacked(attr: str) -> np.ndarray:
        """A spectrum attribute of every policy at every airspeed, (controller, airspeed, frequency)."""
        return np.stack([np.stack([getattr(sp, attr) for sp in by_speed]) for by_speed in spectra_by_speed], axis=1)

    dims = ("controller", "airspeed", "frequency")
    ds = xr.Dataset(
        {"wrbm_attenuation": _var(dims, stacked("attenuation_db"), "dB",
                                  "20 log10 |H_closed / H_open|, gust -> WRBM, H1 from the chirp"),
         "coherence_open": _var(dims[1:], stacked("coherence_open")[0], "1",
                                "magnitude-squared coherence gust -> WRBM, open loop"),
         "coherence_closed": _var(dims, stacked("coherence_closed"), "1",
                                  "magnitude-squared coherence gust -> WRBM, closed loop"),
         "rms_deflection": _var(("controller", "airspeed", "flap"), np.stack(deflection, axis=1), "degree",
                                "RMS realised flap deflection over the chirp"),
         "rms_rate": _var(("controller", "airspeed", "flap"), np.stack(rate, axis=1), "degree/s",
                          "RMS flap rate over the chirp (backward differences)")},
        coords={"controller": ("controller", names, {"units": "1"}),
                "airspeed": ("airspeed", speeds, {"units": "m/s"}),
                "frequency": ("frequency", spectra_by_speed[0][0].frequency_hz, {"units": "Hz"}),
                "flap": ("flap", list(FLAP_NAMES), {"units": "1"})},
        attrs={"min_coherence": s.min_coherence})
    return ds, metrics


# ---- 5. harmonic gusts over frequency, one and two generators (Figs. 12/13, simulation) --------------------
def harmonic_sweep(s: Scenario):
    v = s.verify.harmonic
    model = s.nominal_model
    f_ref = s.reference_hz
    freqs = with_frequency([float(f) for f in v.frequencies_hz], f_ref)
    n_t = s.steps(v.duration_s)
    gens = [1, 2]
    gusts = np.stack([harmonic(n_t, model.dt, f, s.amplitude(g)) for g in gens for f in freqs])
    batch = np.repeat(gusts, 2, axis=0)
    sched = np.tile(_open_closed(n_t), (len(gusts), 1))
    r = s.plant.simulate(model, s.nominal_policy, batch, outputs=(WRBM,), schedule=sched)
    wrbm = r.output(WRBM).reshape(len(gens), len(freqs), 2, n_t)
    p2p = np.empty((len(gens), len(freqs), 2))
    for i, f in enumerate(freqs):
        p2p[:, i] = harmonic_peak_to_peak(wrbm[:, i], model.dt, f, transient_s=float(v.transient_s))

    # The same at the reference frequency on the linear training plant, for the linear-vs-nonlinear comparison.
    ref = np.stack([harmonic(n_t, model.dt, f_ref, s.amplitude(g)) for g in gens])
    lin = s.plant.linear().simulate(model, s.nominal_policy, ref, outputs=(WRBM,))
    lin_p2p = harmonic_peak_to_peak(lin.output(WRBM), model.dt, f_ref, transient_s=float(v.transient_s))
    ds = xr.Dataset(
        {"wrbm_p2p": _var(("generators", "frequency", "loop"), p2p, "N m",
                          "steady peak-to-peak WRBM (median over cycles), nonlinear verification plant"),
         "wrbm_p2p_linear_reference": _var(("generators",), lin_p2p, "N m",
                                           "closed-loop peak-to-peak WRBM on the linear plant at the reference "
                                           "frequency")},
        coords={"generators": ("generators", gens, {"units": "1"}),
                "frequency": ("frequency", freqs, {"units": "Hz"}),
                "loop": ("loop", list(LOOPS), {"units": "1"})},
        attrs={"reference_frequency_hz": f_ref})
    metrics = {}
    for gi, g in enumerate(gens):
        sel = ds.wrbm_p2p.sel(generators=g).interp(frequency=f_ref)
        ol, cl = float(sel.sel(loop="open")), float(sel.sel(loop="closed"))
        metrics[keys.wrbm_p2p("open", f_ref, g)] = ol
        metrics[keys.wrbm_p2p("closed", f_ref, g)] = cl
        metrics[keys.wrbm_reduction(f_ref, g)] = float(reduction_pct(ol, cl))
        metrics[keys.wrbm_reduction(f_ref, g, linear_plant=True)] = float(reduction_pct(ol, lin_p2p[gi]))
    if s.plant.nonlinear:
        metrics.update(_saturated_fractions(s, gens))
    return ds, metrics


def _saturated_fractions(s: Scenario, gens) -> dict:
    """P2's "finite authority": the share of the steady harmonic record at the reference frequency during
    which an active flap of the nominal policy runs at its rate limit (>= 98 % of it) or sits at its stop, per
    number of gust generators (``harmonic_flap_saturated_fraction_<g>gen``)."""
    v = s.verify.harmonic
    model = s.nominal_model
    n_t = s.steps(v.duration_s)
    gusts = np.stack([harmonic(n_t, model.dt, s.reference_hz, s.amplitude(g)) for g in gens])
    active = [n.removesuffix("_cmd") for n in s.nominal_policy.command_names]
    r = s.plant.simulate(model, s.nominal_policy, gusts, outputs=tuple(active))
    steady = r.time >= float(v.transient_s)
    n = len(FLAP_NAMES)
    params = s.plant.actuators
    rate_limit = limit_or_inf(params.rate_limit_rads, n)
    # the measured flap stops lie half a backlash inside the servo stops
    half_play = 0.5 * (params.per_flap("backlash_rad", n) if params.backlash_rad is not None else np.zeros(n))
    stop = limit_or_inf(params.position_limit_rad, n) - half_play
    out = {}
    for gi, g in enumerate(gens):
        saturated = np.zeros(steady.sum(), dtype=bool)
        for name in active:
            j = FLAP_NAMES.index(name)
            x = r.output(name)[gi]
            rate = np.abs(np.diff(x, prepend=x[0])) / model.dt
            saturated |= (rate >= 0.98 * rate_limit[j])[steady] | (np.abs(x) >= stop[j] - 1e-6)[steady]
        out[keys.per_generators("harmonic_flap_saturated_fraction", g)] = float(saturated.mean())
    return out


# ---- 6. sequential activation (Fig. 14) ---------------------------------------------------------------------
def sequential_activation(s: Scenario):
    v = s.verify.sequential
    model = s.nominal_model
    order = [name for name in v.order if name in s.policies]
    segment_n = int(round(v.segment_s / model.dt))
    sched = np.concatenate([np.full(segment_n, OFF)] + [np.full(segment_n, i) for i in range(len(order))]
                           + [np.full(segment_n + 1, OFF)])
    n_t = sched.size
    f = s.frequency(v.frequency_hz)
    gust = harmonic(n_t, model.dt, f, s.amplitude(int(v.generators)))
    r = s.plant.simulate(model, [s.policies[n] for n in order], gust, outputs=(WRBM,) + FLAP_OUTPUTS,
                         schedule=sched)
    # The same run on the linear training plant: tells a policy that fails when switched on in a running gust
    # (its training episodes all start at rest) from one that the nonlinear blocks upset.
    linear = s.plant.linear().simulate(model, [s.policies[n] for n in order], gust, outputs=(WRBM,),
                                       schedule=sched)
    labels = ["off"] + order + ["off"]
    t = r.time

    def segment_p2p(wrbm):
        return [interval_peak_to_peak(t, wrbm, f, i * v.segment_s, (i + 1) * v.segment_s,
                                      settle_s=float(v.settle_s)) for i in range(len(labels))]

    p2p = segment_p2p(r.output(WRBM)[0])
    p2p_linear = segment_p2p(linear.output(WRBM)[0])
    deflection = np.stack([r.output(fl)[0] for fl in FLAP_OUTPUTS])
    ds = xr.Dataset(
        {"wrbm": _var(("time",), r.output(WRBM)[0], "N m", "wing-root bending moment Mx"),
         "flap_deflection": _var(("flap", "time"), deflection, "rad", "realised flap deflection"),
         "active_controller": _var(("time",), sched, "1", "index into the 'controllers' attribute, -1 = off"),
         "segment_wrbm_p2p": _var(("segment",), p2p, "N m", "steady peak-to-peak WRBM per segment"),
         "segment_wrbm_p2p_linear_plant": _var(("segment",), p2p_linear, "N m",
                                               "the same on the linear training plant")},
        coords={"time": _time_coord(n_t, model.dt), "flap": ("flap", list(FLAP_NAMES), {"units": "1"}),
                "segment": ("segment", np.arange(len(labels)), {"units": "1"}),
                "segment_label": ("segment", labels, {"units": "1"}),
                "segment_start": ("segment", np.arange(len(labels)) * float(v.segment_s), {"units": "s"})},
        attrs={"controllers": ",".join(order), "frequency_hz": f, "generators": int(v.generators)})
    metrics = {keys.sequential_segment(i, lab): float(p) for i, (lab, p) in enumerate(zip(labels, p2p))}
    metrics.update({keys.sequential_segment(i, lab, linear_plant=True): float(p)
                    for i, (lab, p) in enumerate(zip(labels, p2p_linear))})
    # A switch without transients: the first cycles after each switch stay within the settled envelope.
    metrics["sequential_max_switch_overshoot_pct"] = _switch_overshoot(t, r.output(WRBM)[0], f, v, p2p)
    return ds, metrics


def _switch_overshoot(t, wrbm, f, v, p2p) -> float:
    """Largest peak-to-peak in the first settle window after a controller switch, relative to the larger of the
    settled values before and after it, in percent above that (0 when no cycle exceeds it)."""
    worst = 0.0
    for i in range(1, len(p2p)):
        start = i * v.segment_s
        window = (t >= start) & (t < start + v.settle_s)
        peak = np.ptp(wrbm[window])
        reference = max(p2p[i - 1], p2p[i])
        worst = max(worst, 100.0 * (peak / reference - 1.0))
    return float(worst)


# ---- 7. rate-limit injection (Fig. 15) ----------------------------------------------------------------------
def rate_limit_injection(s: Scenario):
    v = s.verify.rate_limit
    model = s.nominal_model
    n_t = s.steps(v.duration_s)
    t = np.arange(n_t) * model.dt
    on = (t >= v.controller_on_s) & (t < v.controller_off_s)
    f = s.frequency(v.frequency_hz)
    gust = harmonic(n_t, model.dt, f, s.amplitude(int(v.generators)))
    if not s.plant.nonlinear:
        raise ValueError("rate-limit injection needs the nonlinear actuator model")
    event = rate_limit_event(float(v.injection_s), str(v.flap), np.radians(float(v.rate_limit_degs)))
    r = s.plant.simulate(model, s.nominal_policy, gust, outputs=(WRBM, str(v.flap)), schedule=on,
                         actuator_events=[event])
    wrbm, flap = r.output(WRBM)[0], r.output(str(v.flap))[0]
    # Backward differences: rate[k] is the mean rate over the sample interval ending at t[k]. The reduced limit
    # acts from the actuator step at the injection sample on, i.e. on the intervals ending after it (a central
    # difference would mix one interval on each side of the switch and exceed both limits' meaning).
    rate = np.diff(flap, prepend=flap[0]) / model.dt
    k_injection = int(np.ceil(float(v.injection_s) / model.dt - 1e-9))
    limited = np.arange(n_t) > k_injection
    settle = float(v.settle_s)
    before = interval_peak_to_peak(t, wrbm, f, v.controller_on_s, v.injection_s, settle_s=settle)
    after = interval_peak_to_peak(t, wrbm, f, v.injection_s, v.controller_off_s, settle_s=settle)
    # the cycle-to-cycle scatter of the two windows: a rise smaller than it is noise, not the rate limit
    spread = np.hypot(per_cycle_peak_to_peak(t, wrbm, f, v.controller_on_s, v.injection_s, settle).std(ddof=1),
                      per_cycle_peak_to_peak(t, wrbm, f, v.injection_s, v.controller_off_s, settle).std(ddof=1))
    open_loop = interval_peak_to_peak(t, wrbm, f, 0.0, v.controller_on_s, settle_s=min(settle, 2.0))
    flap_limits = np.broadcast_to(np.asarray(s.plant.actuators.rate_limit_rads, dtype=float), (len(FLAP_NAMES),))
    nominal_limit = float(np.degrees(flap_limits[FLAP_NAMES.index(str(v.flap))]))
    limit = np.where(limited, float(v.rate_limit_degs), nominal_limit)
    ds = xr.Dataset(
        {"wrbm": _var(("time",), wrbm, "N m", "wing-root bending moment Mx"),
         "flap_deflection": _var(("time",), flap, "rad", f"realised {v.flap} deflection"),
         "flap_rate": _var(("time",), rate, "rad/s", f"{v.flap} rate (backward differences)"),
         "rate_limit": _var(("time",), limit, "degree/s", f"{v.flap} rate limit in force"),
         "gla_active": _var(("time",), on.astype(np.int8), "1", "controller active (1) or not (0)")},
        coords={"time": _time_coord(n_t, model.dt)},
        attrs={"injection_s": float(v.injection_s), "frequency_hz": f, "generators": int(v.generators)})
    metrics = {"rate_limit_wrbm_p2p_open_nm": open_loop, "rate_limit_wrbm_p2p_before_nm": before,
               "rate_limit_wrbm_p2p_after_nm": after,
               "rate_limit_wrbm_increase_pct": float(100.0 * (after / before - 1.0)),
               "rate_limit_wrbm_scatter_pct": float(100.0 * spread / before),
               "rate_limit_cut_degs": float(v.rate_limit_degs),
               "rate_limit_flap_rate_max_before_degs": float(np.degrees(np.abs(rate[on & ~limited]).max())),
               "rate_limit_flap_rate_max_after_degs": float(np.degrees(np.abs(rate[on & limited]).max()))}
    return ds, metrics


# ---- 8. linearised stability ----------------------------------------------------------------------------------
def jacobian_steps(policy: Controller, stability_cfg: VerifyStabilityConfig) -> np.ndarray:
    """Finite-difference steps (n_obs,) of the policy Jacobian: ``fd_step_acc_ms2`` [m/s^2] for the
    accelerometers, ``fd_step_flap_rad`` [rad] for the flap deflections (the typed ``verify.stability``)."""
    st = group(stability_cfg, VerifyStabilityConfig, "verify.stability")
    return np.array([float(st.fd_step_acc_ms2) if n.startswith("acc_") else float(st.fd_step_flap_rad)
                     for n in policy.observation_names])


def _loop_metrics(analysis: stability.LoopAnalysis, u: float, prefix: str = "") -> dict:
    """Metric keys of one :class:`~pipeline.sim.stability.LoopAnalysis` at airspeed ``u`` [m/s]; margins are
    None where the loop is unstable (``closed_loop_stable_<U>`` says so)."""
    k = lambda name: prefix + keys.per_airspeed(name, u)  # noqa: E731
    disk = analysis.disk
    return {k("closed_loop_spectral_radius"): analysis.spectral_radius,
            k("closed_loop_stable"): analysis.stable,
            # where the least stable pole sits says what to fix (a flap loop near Nyquist, a structural mode, ...)
            k("closed_loop_largest_pole_frequency_hz"): analysis.largest_pole_frequency_hz,
            k("closed_loop_min_damping"): analysis.min_damping,
            k("closed_loop_min_damping_frequency_hz"): analysis.min_damping_frequency_hz,
            k("gain_margin_db"): analysis.gain_margin_db,
            k("gain_margin_frequency_hz"): analysis.gain_margin_frequency_hz,
            k("phase_margin_deg"): analysis.phase_margin_deg,
            k("phase_margin_frequency_hz"): analysis.phase_margin_frequency_hz,
            k("disk_margin"): None if disk is None else disk.alpha,
            k("disk_gain_margin_db"): None if disk is None else disk.gain_margin_db,
            k("disk_phase_margin_deg"): None if disk is None else disk.phase_margin_deg,
            k("sensitivity_peak_db"): None if disk is None else disk.sensitivity_peak_db}


def _worst(values) -> float | None:
    """The smallest of some margins; None if any is None (an unstable loop has no margin)."""
    values = list(values)
    if not values or any(v is None for v in values):
        return None
    return float(min(values))


def linearised_stability(s: Scenario, training_model: bool = True):
    """The deployed loop, linearised: every policy's Jacobian at zero observation in feedback with the
    implementation loop (:meth:`ImplementationPlant.loop_model`: identified dead time, lag and scaling, sensor
    delay, the model's sensor filter, the hold) at every airspeed of the envelope grid; stability, loop-at-a-time
    and disk margins, sensitivity peak. The training model's loop (the model's own actuators, ideal sensors) of the
    nominal policy is kept under ``training_model_*`` keys at the verification airspeeds, for comparison
    (``training_model=False``: not analysed and not in the metrics -- the checkpoint gates read none of it)."""
    v = s.verify.stability
    band = tuple(float(b) for b in v.damping_band_hz)
    freqs = np.geomspace(float(v.frequency_min_hz), 0.5 / s.nominal_model.dt, int(v.n_frequencies))
    speeds = sorted(s.envelope)
    # a static policy's Jacobian K, or (A, B, C, D) of one with states (a SAC actor's command register)
    jacobians = {name: stability.linearised_controller(p, jacobian_steps(p, v)) for name, p in s.policies.items()}
    policy = s.nominal_policy
    linear, u0 = jacobians[s.nominal_set]
    K = linear if isinstance(linear, np.ndarray) else linear[3]    # the direct (memoryless) part
    poles, dampings, pole_freqs, loop, metrics = [], [], [], [], {}
    for u in speeds:
        model = s.envelope[u]
        loop_model = s.plant.loop_model(model)
        for name, p in s.policies.items():
            analysis = stability.analyse_loop(loop_model, p.observation_names, p.command_names, jacobians[name][0],
                                              freqs, band)
            if name != s.nominal_set:
                metrics.update({key: value for key, value in _loop_metrics(
                    analysis, u, keys.per_actuator_set("", name)).items()
                    if "closed_loop_stable" in key or "disk_" in key or "spectral_radius" in key})
                continue
            metrics.update(_loop_metrics(analysis, u))
            metrics[keys.per_airspeed("open_loop_min_damping", u)] = stability.open_loop_poles(
                model).min_damping(band)[0]
            closed = analysis.poles
            poles.append(closed.poles), dampings.append(closed.damping), pole_freqs.append(closed.frequency_hz)
            loop.append(analysis.loop_transfer[:, 0] if analysis.loop_transfer is not None
                        else stability.input_loop_transfer(
                            stability.plant_responses(loop_model, policy.observation_names, policy.command_names,
                                                      (), freqs).yu,
                            np.broadcast_to(K, (len(freqs),) + K.shape) if isinstance(linear, np.ndarray)
                            else stability.controller_response(linear, freqs, loop_model.dt), 0))
    for u in sorted(s.models) if training_model else ():
        trained = stability.analyse_loop(s.models[u], policy.observation_names, policy.command_names, linear,
                                         freqs, band)
        trained_metrics = _loop_metrics(trained, u)
        for key in ("closed_loop_spectral_radius", "closed_loop_stable", "gain_margin_db", "phase_margin_deg",
                    "disk_gain_margin_db", "disk_phase_margin_deg"):
            metrics[keys.training_model(keys.per_airspeed(key, u))] = trained_metrics[keys.per_airspeed(key, u)]
    nominal = float(s.flow.airspeed_ms)
    metrics["gain_margin_db"] = metrics[keys.per_airspeed("gain_margin_db", nominal)]
    metrics["phase_margin_deg"] = metrics[keys.per_airspeed("phase_margin_deg", nominal)]
    metrics["implementation_loop_stable_envelope"] = all(metrics[keys.per_airspeed("closed_loop_stable", u)]
                                                         for u in speeds)
    for name in ("gain_margin_db", "phase_margin_deg", "disk_gain_margin_db", "disk_phase_margin_deg"):
        metrics[keys.envelope_min(name)] = _worst(metrics[keys.per_airspeed(name, u)] for u in speeds)
    order = [np.argsort(-np.abs(p)) for p in poles]
    data = {
        "jacobian": _var(("command", "observation"), K, "1",
                         "policy Jacobian at y = 0 [rad per observation unit: m/s^2 or rad]; with a command "
                         "register its direct part (the register's states are in the poles)"),
        "command_at_origin": _var(("command",), u0, "rad", "policy output at zero observation"),
        "pole_real": _var(("airspeed", "pole"), np.stack([p[o].real for p, o in zip(poles, order)]), "1",
                          "closed-loop discrete pole of the implementation loop, real part"),
        "pole_imag": _var(("airspeed", "pole"), np.stack([p[o].imag for p, o in zip(poles, order)]), "1",
                          "closed-loop discrete pole of the implementation loop, imaginary part"),
        "pole_damping": _var(("airspeed", "pole"), np.stack([d[o] for d, o in zip(dampings, order)]), "1",
                             "damping ratio of the equivalent continuous pole"),
        "pole_frequency": _var(("airspeed", "pole"), np.stack([f[o] for f, o in zip(pole_freqs, order)]), "Hz",
                               "frequency of the equivalent continuous pole")}
    coords = {"airspeed": ("airspeed", speeds, {"units": "m/s"}),
              "command": ("command", list(policy.command_names), {"units": "1"}),
              "observation": ("observation", list(policy.observation_names), {"units": "1"}),
              "frequency": ("frequency", freqs, {"units": "Hz"})}
    data["loop_gain_real"] = _var(("airspeed", "frequency"), np.stack(loop).real, "1",
                                  "Re L, L = -K G, implementation loop broken at the first command")
    data["loop_gain_imag"] = _var(("airspeed", "frequency"), np.stack(loop).imag, "1",
                                  "Im L, L = -K G, implementation loop broken at the first command")
    calm_data, calm_metrics = _calm_air(s, float(v.calm_air_s))
    data.update(calm_data)
    metrics.update(calm_metrics)
    coords["plant"] = ("plant", ["linear", "nonlinear"], {"units": "1"})
    coords["actuator_set"] = ("actuator_set", list(s.policies), {"units": "1"})
    coords["flap"] = ("flap", list(FLAP_NAMES), {"units": "1"})
    return xr.Dataset(data, coords=coords), metrics


# ---- 9. limit-cycle probes (issue 20) -------------------------------------------------------------------------
def limit_cycles(s: Scenario):
    """Self-sustained oscillations of the deployed loop: every policy in calm air with the sensor noise on the
    nonlinear plant at every airspeed of the envelope grid (``verify.limit_cycles.calm_air_s``), and the nominal
    policy's flap after the chirp and after each 1-cos gust. Per record: flap standard deviation, RMS above
    ``high_pass_factor`` times the reference frequency and the dominant frequency, of the active flap that moves
    most; metrics ``limit_cycle_*`` (nominal policy; other sets with ``set_<name>_`` in front)."""
    c = s.verify.limit_cycles
    dt = s.nominal_model.dt
    high_pass = float(c.high_pass_factor) * s.reference_hz
    sets = list(s.policies)
    speeds = sorted(s.envelope)
    n_t = s.steps(float(c.calm_air_s))
    keep = np.arange(n_t) * dt >= float(c.settle_s)
    calm = np.zeros((len(sets), n_t))
    one_policy_per_run = np.repeat(np.arange(len(sets))[:, None], n_t, axis=1)
    std = np.empty((len(sets), len(speeds)))
    high = np.empty_like(std)
    dominant = np.empty_like(std)
    wrbm_std = np.empty_like(std)
    histories = np.empty((len(speeds), keep.sum()))
    for j, u in enumerate(speeds):
        r = s.plant.simulate(s.envelope[u], [s.policies[n] for n in sets], calm, outputs=(WRBM,) + FLAP_OUTPUTS,
                             schedule=one_policy_per_run)
        flaps = np.stack([r.output(f)[:, keep] for f in FLAP_OUTPUTS], axis=1)          # (set, flap, time)
        stats = oscillation_statistics(flaps, dt, high_pass)
        worst = np.argmax(stats.std, axis=1)
        rows = np.arange(len(sets))
        std[:, j], high[:, j] = stats.std[rows, worst], stats.high_frequency_rms[rows, worst]
        dominant[:, j] = stats.dominant_frequency_hz[rows, worst]
        wrbm_std[:, j] = r.output(WRBM)[:, keep].std(axis=-1)
        histories[j] = flaps[sets.index(s.nominal_set), worst[sets.index(s.nominal_set)]]
    high_pass_hz = high_pass
    metrics = {}
    runs = s.nominal_chirp_runs()                        # open loop, then every policy
    for i, name in enumerate(sets):
        prefix = "" if name == s.nominal_set else keys.per_actuator_set("", name)
        if name == s.nominal_set:
            for j, u in enumerate(speeds):
                metrics[keys.limit_cycle("flap_std_deg", keys.per_airspeed("calm", u))] = float(np.degrees(std[i, j]))
                metrics[keys.limit_cycle("hf_flap_rms_deg", keys.per_airspeed("calm", u))] = float(
                    np.degrees(high[i, j]))
                metrics[keys.limit_cycle("frequency_hz", keys.per_airspeed("calm", u))] = float(dominant[i, j])
        metrics[prefix + keys.limit_cycle("flap_std_deg", "calm_max")] = float(np.degrees(std[i].max()))
        metrics[prefix + keys.limit_cycle("hf_flap_rms_deg", "calm_max")] = float(np.degrees(high[i].max()))
        # every policy's tail after the chirp; the 1-cos gusts run for the nominal policy only
        tails = {"chirp_tail": chirp_tail(s, runs, 1 + i)}
        if name == s.nominal_set:
            tails.update({f"tail_{keys.gradient_tag(h)}": record for h, record in one_minus_cos_tails(s).items()})
        worst = tail_statistics(tails, dt, high_pass_hz)
        for label, (tail_std, tail_high) in worst.items():
            metrics[prefix + keys.limit_cycle("flap_std_deg", label)] = tail_std
            metrics[prefix + keys.limit_cycle("hf_flap_rms_deg", label)] = tail_high
        metrics[prefix + keys.limit_cycle("flap_std_deg", "max")] = float(max(
            [np.degrees(std[i].max())] + [v[0] for v in worst.values()]))
        metrics[prefix + keys.limit_cycle("hf_flap_rms_deg", "max")] = float(max(
            [np.degrees(high[i].max())] + [v[1] for v in worst.values()]))
    ds = xr.Dataset(
        {"flap_std": _var(("actuator_set", "airspeed"), std, "rad",
                          "calm air: standard deviation of the most active flap's deflection after settling"),
         "flap_high_frequency_rms": _var(("actuator_set", "airspeed"), high, "rad",
                                         f"calm air: RMS flap deflection above {high_pass:.3g} Hz"),
         "dominant_frequency": _var(("actuator_set", "airspeed"), dominant, "Hz",
                                    "calm air: largest spectral line of the flap deflection"),
         "wrbm_std": _var(("actuator_set", "airspeed"), wrbm_std, "N m", "calm air: WRBM standard deviation"),
         "nominal_flap_deflection": _var(("airspeed", "time"), histories, "rad",
                                         "calm air: the nominal policy's most active flap after settling")},
        coords={"actuator_set": ("actuator_set", sets, {"units": "1"}),
                "airspeed": ("airspeed", speeds, {"units": "m/s"}),
                "time": ("time", np.arange(keep.sum()) * dt + float(c.settle_s), {"units": "s"})},
        attrs={"high_pass_hz": high_pass, "calm_air_s": float(c.calm_air_s),
               "sensor_noise_ms2": float(s.plant.sensor_noise_ms2)})
    return ds, metrics


def calm_air_settling(s: Scenario, duration_s: float):
    """Every policy in calm air on the linear and the nonlinear plant (see :func:`_calm_air`) as a dataset:
    ``calm_air_flap_mean``, ``calm_air_flap_std`` (plant, actuator_set, flap) [rad]; and the metrics."""
    data, metrics = _calm_air(s, duration_s)
    coords = {"plant": ("plant", ["linear", "nonlinear"], {"units": "1"}),
              "actuator_set": ("actuator_set", list(s.policies), {"units": "1"}),
              "flap": ("flap", list(FLAP_NAMES), {"units": "1"})}
    return xr.Dataset(data, coords=coords), metrics


def _calm_air(s: Scenario, duration_s: float):
    """Every policy in calm air on the linear and on the nonlinear plant (second half of the record). Metrics of
    the nominal policy are named ``calm_air_*_{linear,nonlinear}``, the others get the set name appended.

    The linearisation says whether the origin is a stable equilibrium; this says where the loop actually
    settles: a sound policy stays near zero deflection (sensor noise only), an unstable one parks the flap
    at its saturated deflection (a static load offset the peak-to-peak numbers do not see) or oscillates.
    """
    n_t = s.steps(duration_s)
    sets = list(s.policies)
    calm = np.zeros((len(sets), n_t))
    one_policy_per_run = np.repeat(np.arange(len(sets))[:, None], n_t, axis=1)
    half = slice(n_t // 2, None)
    mean, spread, metrics = [], [], {}
    for label, plant in (("linear", s.plant.linear()), ("nonlinear", s.plant)):
        r = plant.simulate(s.nominal_model, [s.policies[n] for n in sets], calm, outputs=(WRBM,) + FLAP_OUTPUTS,
                           schedule=one_policy_per_run)
        flaps = np.stack([r.output(f)[:, half] for f in FLAP_OUTPUTS], axis=1)   # (set, flap, time)
        mean.append(flaps.mean(axis=-1)), spread.append(flaps.std(axis=-1))
        for i, name in enumerate(sets):
            worst = int(np.argmax(np.abs(flaps[i]).max(axis=-1)))
            other = None if name == s.nominal_set else name
            metrics[keys.calm_air("flap_mean_deg", label, other)] = float(np.degrees(flaps[i, worst].mean()))
            metrics[keys.calm_air("flap_std_deg", label, other)] = float(np.degrees(flaps[i, worst].std()))
            metrics[keys.calm_air("wrbm_mean_nm", label, other)] = float(r.output(WRBM)[i, half].mean())
    dims = ("plant", "actuator_set", "flap")
    data = {"calm_air_flap_mean": _var(dims, np.stack(mean), "rad",
                                       "mean flap deflection in calm air, second half of the record"),
            "calm_air_flap_std": _var(dims, np.stack(spread), "rad",
                                      "standard deviation of the flap deflection in calm air")}
    return data, metrics
