"""Deployment gates of a policy: verification quantities on the nonlinear plant with noise, and their limits.

A policy is fit to deploy when, on the implementation-aware verification plant (identified actuators, sensor
delay and noise), its linearised loop has margins at every verification airspeed, it stays quiet in calm air,
it reduces every discrete gust, and it amplifies no load that matters. :func:`gate_quantities` measures these
by running the verification scenarios themselves (:mod:`pipeline.verification.scenarios`; no physics here), on
a configuration cut down to what the gates need (the harmonic sweep only around the reference frequency).
:class:`Gates` holds the limits (``train.selection.gates``, each ``null`` = not gated), validated with the key
named, and :meth:`Gates.check` says which gates a set of quantities misses. A training evaluates every
checkpoint of every seed through one :class:`GateEvaluator`, which does what does not depend on the controller
once (the cut configuration, the gust responses, the open-loop runs) and gives :func:`gate_quantities`' numbers
bit for bit.

Quantity keys are those of ``metrics/verify.json`` (``gain_margin_db_30ms``, ``calm_air_flap_std_deg_nonlinear``,
``chirp_max_amplification_db_40ms`` (gated: coherent and within 20 dB of the open-loop peak), ``wrbm_reduction_pct_8p6hz_1gen``, ...), plus ``reference_frequency_hz``, ``one_minus_cos_attenuation_db_max`` (the largest over
the gust gradients H) and, for the single-policy sequence off -> policy -> off,
``sequential_max_switch_overshoot_pct`` (the verify stage switches through all actuator sets instead).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Mapping

import numpy as np
from pipeline.io import metric_keys as keys
from pipeline.io.errors import ConfigError
from pipeline.settings import FlowConfig, GustConfig, VerifyConfig, group
from pipeline.settings.train import GatesConfig

# gate name -> (quantity key template, "min" | "max"); {u} is the airspeed tag (30, 40, 50)
_PER_AIRSPEED = {
    "gain_margin_db_min": ("gain_margin_db_{u}ms", "min"),
    "phase_margin_deg_min": ("phase_margin_deg_{u}ms", "min"),
    "amplification_db_max": ("chirp_max_amplification_db_{u}ms", "max"),
}
_SINGLE = {
    "calm_air_flap_std_deg_max": ("calm_air_flap_std_deg_nonlinear", "max"),
    "one_minus_cos_attenuation_db_max": ("one_minus_cos_attenuation_db_max", "max"),
    "reduction_pct_1gen_min": (None, "min"),      # keys.wrbm_reduction(reference frequency, 1)
    "rate_limit_increase_pct_min": ("rate_limit_wrbm_increase_pct", "min"),
    "switch_overshoot_pct_max": ("sequential_max_switch_overshoot_pct", "max"),
    "attenuation_db_min": (None, "min"),          # chirp_max_attenuation_db_<nominal airspeed>ms
    "limit_cycle_flap_std_deg_max": (keys.limit_cycle("flap_std_deg", "max"), "max"),
    "limit_cycle_hf_flap_rms_deg_max": (keys.limit_cycle("hf_flap_rms_deg", "max"), "max"),
}


@dataclass(frozen=True)
class Gates:
    """Limits a policy must meet on the verification plant (``None``: not gated).

    Margins [dB, deg] and the gated amplification [dB] are required at every airspeed of ``airspeeds_ms``
    (m/s); margins are loop-at-a-time at the flap command and exist only for single-flap policies -- for
    several flaps the gate requires the linearised loop to be stable at those airspeeds instead.
    ``calm_air_flap_std_deg_max`` [deg]: largest flap std in calm air with sensor noise;
    ``one_minus_cos_attenuation_db_max`` [dB]: every 1-cos gust's closed/open peak-to-peak ratio;
    ``reduction_pct_1gen_min`` [%]: the harmonic WRBM reduction at the reference frequency, one generator;
    ``rate_limit_increase_pct_min`` [%]: WRBM change when the rate limit is cut (P3: it must rise, so > 0;
    the check also requires it to stay below the open loop) -- for the nominal set only (quantities with
    ``rate_limit_gate_applies`` = 0 are not gated on it, as verify runs P3 for ``verify.nominal_set`` only);
    ``switch_overshoot_pct_max`` [%]: P4;
    ``attenuation_db_min`` [dB]: the largest chirp attenuation of the WRBM (open/closed) at the nominal airspeed
    ``nominal_airspeed_ms`` of the quantities (P5: the paper's 18-19 dB at 30 m/s);
    ``limit_cycle_flap_std_deg_max`` / ``limit_cycle_hf_flap_rms_deg_max`` [deg]: the largest flap standard
    deviation / high-frequency RMS over the limit-cycle probes (calm air with noise at every envelope airspeed,
    the chirp and 1-cos tails).

    Margins and stability are those of the implementation loop (:meth:`~pipeline.sim.implementation.
    ImplementationPlant.loop_model`): a loop that is unstable there has no margin and misses the margin gates.
    """

    airspeeds_ms: tuple[float, ...]
    gain_margin_db_min: float | None = None
    phase_margin_deg_min: float | None = None
    amplification_db_max: float | None = None
    calm_air_flap_std_deg_max: float | None = None
    one_minus_cos_attenuation_db_max: float | None = None
    reduction_pct_1gen_min: float | None = None
    rate_limit_increase_pct_min: float | None = None
    switch_overshoot_pct_max: float | None = None
    attenuation_db_min: float | None = None
    limit_cycle_flap_std_deg_max: float | None = None
    limit_cycle_hf_flap_rms_deg_max: float | None = None

    @classmethod
    def from_config(cls, node, key: str = "train.selection.gates") -> "Gates":
        """From a gates node (a mapping, a DictConfig or the typed :class:`~pipeline.settings.train.GatesConfig`)
        checked by the schema -- unknown names, non-numbers, non-finite values fail with the key named; the
        airspeeds must be given (:func:`~pipeline.control.training.selection_settings` fills them from
        ``flow.airspeeds_ms``)."""
        settings = group(node, GatesConfig, key)
        if not settings.airspeeds_ms:
            raise ConfigError(f"{key}.airspeeds_ms", "airspeeds_ms", "a non-empty list of airspeeds > 0 [m/s]",
                              repr(settings.airspeeds_ms))
        values = {f.name: getattr(settings, f.name) for f in fields(cls)}
        return cls(**{name: (tuple(float(u) for u in v) if name == "airspeeds_ms" else
                             None if v is None else float(v)) for name, v in values.items()})

    def active(self) -> list[str]:
        """Names of the gates that are set."""
        return [f.name for f in fields(self) if f.name != "airspeeds_ms" and getattr(self, f.name) is not None]

    def check(self, quantities: Mapping[str, float]) -> list[str]:
        """Gates missed by ``quantities`` (from :func:`gate_quantities`), each as ``"key value vs limit"``;
        a quantity that is missing or not finite misses its gate. Empty list: all gates passed."""
        missed = []

        def test(gate, key, sense, limit):
            value = quantities.get(key)
            ok = value is not None and np.isfinite(value) and (value >= limit if sense == "min" else value <= limit)
            # an infinite margin (no crossing) is the best case, not a missing number
            if value is not None and sense == "min" and value == np.inf:
                ok = True
            if not ok:
                shown = "missing" if value is None else f"{value:.3g}"
                missed.append(f"{gate}: {key} = {shown} ({'>=' if sense == 'min' else '<='} {limit:g})")

        single_flap = quantities.get("n_commands", 1) == 1
        for gate, (template, sense) in _PER_AIRSPEED.items():
            limit = getattr(self, gate)
            if limit is None:
                continue
            speeds = self.airspeeds_ms
            if gate == "amplification_db_max":
                # the chirp runs at the verification airspeeds only: the gate airspeeds that have one (at least
                # the nominal airspeed must, else the gate misses)
                speeds = [u for u in self.airspeeds_ms if template.format(u=f"{u:g}") in quantities] or \
                    [quantities.get("nominal_airspeed_ms", self.airspeeds_ms[0])]
            for u in speeds:
                if gate != "amplification_db_max" and not single_flap:
                    key = f"closed_loop_spectral_radius_{u:g}ms"
                    value = quantities.get(key)
                    if value is None or not value < 1.0:
                        missed.append(f"{gate}: {key} = {value} (< 1, margins need one flap)")
                    continue
                test(gate, template.format(u=f"{u:g}"), sense, limit)
        p3_applies = quantities.get("rate_limit_gate_applies", 1.0) != 0.0
        for gate, (key, sense) in _SINGLE.items():
            limit = getattr(self, gate)
            if gate == "rate_limit_increase_pct_min" and not p3_applies:
                continue
            if limit is not None:
                if gate == "attenuation_db_min":
                    if "nominal_airspeed_ms" not in quantities:
                        missed.append(f"{gate}: nominal_airspeed_ms missing")
                        continue
                    key = f"chirp_max_attenuation_db_{quantities['nominal_airspeed_ms']:g}ms"
                elif key is None:
                    if "reference_frequency_hz" not in quantities:
                        missed.append(f"{gate}: reference_frequency_hz missing")
                        continue
                    key = keys.wrbm_reduction(quantities["reference_frequency_hz"], 1)
                test(gate, key, sense, limit)
        if self.rate_limit_increase_pct_min is not None and p3_applies:
            after, open_ = quantities.get("rate_limit_wrbm_p2p_after_nm"), quantities.get("rate_limit_wrbm_p2p_open_nm")
            if after is None or open_ is None or not after < open_:
                missed.append(f"rate_limit_increase_pct_min: rate_limit_wrbm_p2p_after_nm = {after} "
                              f"(< GLA-off {open_})")
        return missed


HARMONIC_NEIGHBOURS_HZ = 0.2
"""The harmonic gusts of the gates: the reference frequency and this far either side (the verify stage
interpolates its sweep at the reference frequency; three points make that exact)."""


def gate_quantities(controller, models: Mapping[float, object], plant, flow: FlowConfig, gust: GustConfig,
                    verify: VerifyConfig, set_name: str, full_harmonic_sweep: bool = False) -> dict:
    """Every gate quantity of ``controller`` on ``plant`` (a :class:`~pipeline.sim.implementation.
    ImplementationPlant`, nonlinear, with noise), with ``models`` by airspeed [m/s] (must include
    ``flow.airspeed_ms``), on the settings of the verify stage: the typed ``flow``, ``gust`` and ``verify`` groups
    (:class:`~pipeline.settings.FlowConfig`, :class:`~pipeline.settings.GustConfig`,
    :class:`~pipeline.settings.VerifyConfig`).
    The harmonic gusts are only the reference frequency (the model's first bending, as in the verify stage) and
    its neighbours ``HARMONIC_NEIGHBOURS_HZ`` either side, unless ``full_harmonic_sweep``.

    The plant's noise generator is re-seeded from ``plant.seed`` so that every call (every checkpoint of a
    training) sees the same noise. Returns a flat dict of floats (see the module docstring for the keys).
    For many controllers on the same models and plant, :class:`GateEvaluator` gives the same numbers for less.
    """
    return GateEvaluator(models, plant, flow, gust, verify, set_name, full_harmonic_sweep)(controller)


class GateEvaluator:
    """:func:`gate_quantities` of many controllers (the checkpoints and seeds of a training) on the same
    ``models`` [m/s -> ASE model], ``plant``, configuration and actuator set, with the same numbers.

    What does not depend on the controller is done once: the configuration cut to the gates' scenarios, the
    reference frequency, the model grids; and, kept from one call to the next, the gust response of every
    model to every gust the scenarios simulate (:func:`~pipeline.sim.engine.simulate`'s ``gust_memo``),
    which is also the whole of every open-loop run (:class:`_GatePlant`). The memo holds ~30 MB for the
    default verification settings (five airspeeds, a SAC actor) for the evaluator's lifetime. Each call starts
    the plant's noise generator again from ``plant.seed``.

    ``reuse=False``: none of that between calls or inside one -- every batch stepped whole on the plant itself,
    each simulation limiting BLAS on its own: the computation as the scenarios do it, which the reusing one must
    equal bit for bit (a test holds them equal; ``benchmarks/bench_gates.py`` times both).
    """

    def __init__(self, models: Mapping[float, object], plant, flow: FlowConfig, gust: GustConfig,
                 verify: VerifyConfig, set_name: str, full_harmonic_sweep: bool = False, reuse: bool = True):
        from pipeline.model.responses import reference_frequency

        f_ref = reference_frequency(models[float(flow.airspeed_ms)], gust.reference_frequency_hz,
                                    gust.reference_frequency_resolution_hz)
        # the single-policy sequence off -> policy -> off; the harmonic gusts around the reference frequency
        verify = dataclasses.replace(verify, sequential=dataclasses.replace(verify.sequential, order=[set_name]))
        if not full_harmonic_sweep:
            verify = dataclasses.replace(verify, harmonic=dataclasses.replace(
                verify.harmonic, frequencies_hz=[f_ref - HARMONIC_NEIGHBOURS_HZ, f_ref + HARMONIC_NEIGHBOURS_HZ]))
        self.flow, self.gust, self.verify = flow, gust, verify
        self.verification = {float(u): models[float(u)] for u in flow.airspeeds_ms if float(u) in models}
        self.envelope = {float(u): models[float(u)] for u in flow.envelope_airspeeds_ms if float(u) in models}
        self.nominal_airspeed_ms = float(flow.airspeed_ms)
        self.plant, self.set_name, self.reuse = plant, set_name, reuse
        self._gust_memo: dict = {}

    def __call__(self, controller) -> dict:
        """The gate quantities of ``controller`` (see :func:`gate_quantities`)."""
        from pipeline.sim.engine import single_threaded_blas

        if not self.reuse:
            return self._quantities(controller)
        with single_threaded_blas():     # once for all the simulations and analyses of this controller
            return self._quantities(controller)

    def _quantities(self, controller) -> dict:
        from pipeline.verification import scenarios

        set_name = self.set_name
        fresh = dataclasses.replace(self.plant)   # the same plant, its noise generator started again from its seed
        s = scenarios.Scenario(models=self.verification, policies={set_name: controller},
                               plant=_GatePlant(fresh, self._gust_memo) if self.reuse else fresh, flow=self.flow,
                               gust=self.gust, verify=self.verify, nominal_set=set_name,
                               envelope_models=self.envelope)
        q: dict = {"n_commands": len(controller.command_names), "nominal_airspeed_ms": self.nominal_airspeed_ms}
        _, m, _, _ = scenarios.chirp_time_histories(s)
        q["chirp_residual_flap_rms_deg"] = m["chirp_residual_flap_rms_deg"]
        _, m = scenarios.airspeed_spectra(s)
        q.update(m)
        _, m = scenarios.one_minus_cos_gusts(s)
        q["one_minus_cos_attenuation_db_max"] = max(m["one_minus_cos_attenuation_db"].values())
        q.update({keys.per_gradient("one_minus_cos_attenuation_db", keys.gradient_of_label(h)): v
                  for h, v in m["one_minus_cos_attenuation_db"].items()})
        _, m = scenarios.harmonic_sweep(s)
        q["reference_frequency_hz"] = float(s.reference_hz)
        for g in (1, 2):
            for linear_plant in (False, True):
                key = keys.wrbm_reduction(s.reference_hz, g, linear_plant=linear_plant)
                q[key] = m[key]
        # P3 is the nominal policy's scenario (verify runs it for verify.nominal_set only; its rate cut acts on
        # verify.rate_limit.flap): other sets are not gated on it
        q["rate_limit_gate_applies"] = float(fresh.nonlinear and set_name == str(s.verify.nominal_set))
        if q["rate_limit_gate_applies"]:
            _, m = scenarios.rate_limit_injection(s)
            q.update({k: m[k] for k in ("rate_limit_wrbm_increase_pct", "rate_limit_wrbm_p2p_after_nm",
                                        "rate_limit_wrbm_p2p_before_nm", "rate_limit_wrbm_p2p_open_nm",
                                        "rate_limit_flap_rate_max_before_degs")})
        _, m = scenarios.sequential_activation(s)
        q["sequential_max_switch_overshoot_pct"] = m["sequential_max_switch_overshoot_pct"]
        _, m = scenarios.linearised_stability(s, training_model=False)    # its training_model_* keys: not gated
        q.update({k: v for k, v in m.items() if k.startswith(("gain_margin_db_", "phase_margin_deg_",
                                                               "closed_loop_spectral_radius_",
                                                               "calm_air_flap_std_deg_", "disk_"))})
        _, m = scenarios.limit_cycles(s)
        q.update(m)
        # an unstable loop has no margin: None -> NaN, which misses every margin gate
        return {k: float("nan") if v is None else float(v) for k, v in q.items()}


class _GatePlant:
    """An :class:`~pipeline.sim.implementation.ImplementationPlant` as the gates simulate it, with the same
    results and everything else the plant's own: in a batch the compiled loop runs, the open-loop runs (no
    controller active at any sample, no actuator event) are the model's gust response alone -- zero flap
    commands leave the actuator chain at rest -- taken from the gust memo; only the runs with a controller are
    stepped, each with the sensor noise it has in the whole batch (``ImplementationPlant.simulate(runs=...)``).
    An open-loop run's observations are not simulated (NaN); no gate reads them. Every simulation passes the
    gust memo on."""

    def __init__(self, plant, gust_memo: dict):
        self.plant, self.gust_memo = plant, gust_memo

    def __getattr__(self, name):      # nonlinear, actuators, sensor_noise_ms2, loop_model, ...
        if name in ("plant", "gust_memo"):
            raise AttributeError(name)
        return getattr(self.plant, name)

    def linear(self) -> "_GatePlant":
        return _GatePlant(self.plant.linear(), self.gust_memo)

    def simulate(self, model, controllers, gust: np.ndarray, outputs, schedule=None, actuator_events=()):
        from pipeline.sim.compiled import unsupported
        from pipeline.sim.engine import simulate
        from pipeline.sim.schedule import OFF, schedule_array

        gust = np.atleast_2d(gust)
        listed = controllers if isinstance(controllers, (list, tuple)) else [controllers]
        sched = schedule_array(schedule, len([c for c in listed if c is not None]), *gust.shape)
        closed = np.flatnonzero(np.any(sched != OFF, axis=1))
        # only the compiled loop steps each run on its own (the numpy loop's products over all runs round
        # differently for fewer runs): a batch the numpy loop would run is simulated whole
        stepped_alone = unsupported([c for c in listed if c is not None], None, None, ()) is None
        if len(actuator_events) or closed.size in (0, gust.shape[0]) or not stepped_alone:
            return self.plant.simulate(model, controllers, gust, outputs, schedule, actuator_events,
                                       gust_memo=self.gust_memo)
        open_loop = np.flatnonzero(np.all(sched == OFF, axis=1))
        stepped = self.plant.simulate(model, controllers, gust, outputs, schedule, runs=closed,
                                      gust_memo=self.gust_memo)
        # the gust response of every signal the batch computes it for: the modal realisation (and so the
        # round-off) of a signal depends on the set of signals realised together
        observed = tuple(dict.fromkeys(n for c in listed if c is not None for n in c.observation_names))
        signals = tuple(dict.fromkeys(observed + tuple(outputs)))
        gust_only = simulate(model, None, gust[open_loop], outputs=signals, gust_memo=self.gust_memo)
        recorded = gust_only.outputs[:, [signals.index(n) for n in outputs]]
        return _with_open_loop_runs(stepped, closed, recorded, open_loop)


def _with_open_loop_runs(stepped, stepped_rows: np.ndarray, open_loop: np.ndarray, open_rows: np.ndarray):
    """One :class:`~pipeline.sim.engine.SimulationResult` of ``len(stepped_rows) + len(open_rows)`` runs from
    the closed-loop runs ``stepped`` (rows ``stepped_rows`` of the batch) and the open-loop outputs
    ``open_loop`` (len(open_rows), n_out, n_t) of rows ``open_rows``: zero flap commands and inputs,
    observations NaN (not simulated) in the open rows."""
    n_runs = stepped_rows.size + open_rows.size

    def merged(closed_part: np.ndarray, open_part: np.ndarray | float) -> np.ndarray:
        out = np.empty((n_runs,) + closed_part.shape[1:])
        out[stepped_rows], out[open_rows] = closed_part, open_part
        return out

    return dataclasses.replace(stepped, outputs=merged(stepped.outputs, open_loop),
                               flap_commands=merged(stepped.flap_commands, 0.0),
                               flap_inputs=merged(stepped.flap_inputs, 0.0),
                               observations=merged(stepped.observations, np.nan))
