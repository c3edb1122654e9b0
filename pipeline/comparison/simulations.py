"""Every controller through the verify stage's own scenario functions on the verification plant.

The scenarios are those of :mod:`pipeline.verification.scenarios`, unchanged, so a number here is computed
exactly as the verify stage computes it for the nominal policy:

- :func:`~pipeline.verification.scenarios.policy_chirp_spectra`: the training chirp at every airspeed, all
  controllers and the open loop in one batch per airspeed (the expensive scenario: 55 s at three airspeeds);
  attenuation spectra, their coherence-gated extremes, RMS flap deflection and rate;
- :func:`~pipeline.verification.scenarios.calm_air_settling`: where each loop settles without gust (flap offset),
  linear and nonlinear plant, all controllers in one batch;
- per controller, :func:`~pipeline.verification.scenarios.harmonic_sweep` at the configured frequencies around
  8.6 Hz (one and two generators, nonlinear plant, plus the linear plant at 8.6 Hz) and
  :func:`~pipeline.verification.scenarios.one_minus_cos_gusts` (Eq. 10, every gradient H).

Seeds: every per-controller scenario runs on a fresh plant from :func:`make_plant`, i.e. with the same seed,
so controllers that observe the same accelerometers meet the same sensor-noise samples; the batched scenarios
draw every run's noise from one seeded generator (statistically identical streams).
"""

from __future__ import annotations

from typing import Callable, Mapping

import numpy as np
import xarray as xr

from pipeline.baselines.comparison import comparison_verify_settings
from pipeline.io import metric_keys as keys
from pipeline.verification import scenarios
from pipeline.sim.response import reduction_pct
from pipeline.settings import FlowConfig, GustConfig, VerifyConfig

WRBM = scenarios.WRBM


def calm_air_offsets(calm: xr.Dataset, name: str) -> dict[str, float]:
    """Per plant, in calm air: the signed mean deflection [deg] of the flap that settles farthest from zero
    (a static load offset) and the largest standard deviation of a flap deflection [deg] (sensor noise only
    for a sound loop; a limit cycle shows here, not in the mean)."""
    out = {}
    for plant in calm.plant.values:
        mean = calm.calm_air_flap_mean.sel(plant=plant, actuator_set=name).values
        out[keys.calm_air("flap_offset_deg", plant)] = float(np.degrees(mean[int(np.argmax(np.abs(mean)))]))
        out[keys.calm_air("flap_std_deg", plant)] = float(np.degrees(
            calm.calm_air_flap_std.sel(plant=plant, actuator_set=name).values.max()))
    return out


def one_minus_cos_peaks(ds: xr.Dataset) -> dict:
    """Peak |WRBM| open and closed loop and its reduction [%] per gradient, from a 1-cos dataset."""
    peak = np.abs(ds.wrbm.values).max(axis=-1)                 # (gradient, loop)
    red = reduction_pct(peak[:, 0], peak[:, 1])
    labels = [keys.gradient_label(h) for h in ds.gradient.values]
    return {"one_minus_cos_peak_wrbm_reduction_pct": dict(zip(labels, red.tolist())),
            "one_minus_cos_peak_wrbm_reduction_pct_min": float(np.min(red)),
            "one_minus_cos_peak_wrbm_nm_open": dict(zip(labels, peak[:, 0].tolist())),
            "one_minus_cos_peak_wrbm_nm_closed": dict(zip(labels, peak[:, 1].tolist()))}


def simulated_scenarios(controllers: Mapping[str, object], models: dict, make_plant: Callable[[], object],
                        flow: FlowConfig, gust: GustConfig, verify: VerifyConfig, harmonic_frequencies_hz,
                        envelope_models: dict | None = None) -> tuple[dict[str, dict], dict[str, xr.Dataset]]:
    """Run the scenarios of the module docstring for every controller.

    ``controllers``: name -> Controller; ``models``: ASE models by airspeed [m/s] (the nominal one is
    ``flow.airspeed_ms``); ``make_plant()``: a fresh verification plant; ``flow``, ``gust``, ``verify``: the typed
    groups; ``harmonic_frequencies_hz``: the harmonic scenario's frequencies [Hz]
    (``controllers.harmonic_frequencies_hz``). Returns per controller a flat
    metrics dict, and the datasets ``chirp`` (:func:`policy_chirp_spectra`), ``calm_air``, ``limit_cycles``
    (:func:`~pipeline.verification.scenarios.limit_cycles` over ``envelope_models``, default ``models``) and
    ``one_minus_cos`` (``wrbm`` (controller, gradient, time) closed loop, ``wrbm_open`` (gradient, time)).
    Every controller gets the limit-cycle probes of the verify stage: calm air over the envelope, its chirp tail
    and its 1-cos tails (``limit_cycle_flap_std_deg_max``, ``limit_cycle_hf_flap_rms_deg_max``).
    """
    names = list(controllers)
    everyone = scenarios.Scenario(models=models, policies=dict(controllers), plant=make_plant(), flow=flow,
                                  gust=gust, verify=verify, nominal_set=names[0], envelope_models=envelope_models)
    limit_ds, limit = scenarios.limit_cycles(everyone)
    high_pass_hz = float(limit_ds.attrs["high_pass_hz"])
    nominal = float(everyone.flow.airspeed_ms)
    chirp, chirp_metrics = scenarios.policy_chirp_spectra(everyone)
    calm, _ = scenarios.calm_air_settling(everyone, float(everyone.verify.stability.calm_air_s))
    at_nominal = chirp.sel(airspeed=nominal)

    harmonic_verify = comparison_verify_settings(verify, harmonic_frequencies_hz)
    metrics: dict[str, dict] = {}
    closed_cos, open_cos = [], None
    for name in names:
        one = scenarios.Scenario(models=models, policies={name: controllers[name]}, plant=make_plant(),
                                 flow=flow, gust=gust, verify=harmonic_verify, nominal_set=name, reference=everyone.reference_hz)
        _, harmonic = scenarios.harmonic_sweep(one)
        cos, cos_metrics = scenarios.one_minus_cos_gusts(one)
        prefix = "" if name == names[0] else keys.per_actuator_set("", name)
        tails = scenarios.tail_statistics({f"tail_{keys.gradient_tag(h)}": record
                                           for h, record in scenarios.one_minus_cos_tails(one).items()},
                                          everyone.nominal_model.dt, high_pass_hz)
        probes = {q: max([limit[prefix + keys.limit_cycle(q, "max")]] + [v[i] for v in tails.values()])
                  for i, q in enumerate(("flap_std_deg", "hf_flap_rms_deg"))}
        closed_cos.append(cos.wrbm.sel(loop="closed", drop=True))
        open_cos = cos.wrbm.sel(loop="open", drop=True) if open_cos is None else open_cos
        rms_deflection = at_nominal.rms_deflection.sel(controller=name).values
        rms_rate = at_nominal.rms_rate.sel(controller=name).values
        metrics[name] = {
            **harmonic, **chirp_metrics[name], **cos_metrics, **one_minus_cos_peaks(cos),
            "chirp_rms_flap_deg": float(rms_deflection.max()),
            "chirp_rms_flap_rate_degs": float(rms_rate.max()),
            **calm_air_offsets(calm, name),
            keys.limit_cycle("flap_std_deg", "calm_max"): limit[prefix + keys.limit_cycle("flap_std_deg", "calm_max")],
            keys.limit_cycle("flap_std_deg", "max"): probes["flap_std_deg"],
            keys.limit_cycle("hf_flap_rms_deg", "max"): probes["hf_flap_rms_deg"],
        }
    one_minus_cos = xr.Dataset(
        {"wrbm": xr.concat(closed_cos, dim="controller").assign_attrs(
            units="N m", description="wing-root bending moment, closed loop"),
         "wrbm_open": open_cos.assign_attrs(units="N m", description="wing-root bending moment, open loop")},
        coords={"controller": ("controller", names, {"units": "1"})})
    return metrics, {"chirp": chirp, "calm_air": calm, "one_minus_cos": one_minus_cos, "limit_cycles": limit_ds}
