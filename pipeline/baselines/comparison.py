"""The baselines through the verification scenarios that matter for the comparison with the SAC policies.

Each baseline runs, on the verification plant (linear ASE model + identified nonlinear actuators and sensors,
:mod:`pipeline.sim.implementation`), through the verification stage's own scenario functions
(:mod:`pipeline.verification.scenarios`), so its numbers are computed exactly like the policies':

- ``harmonic_sweep`` restricted to the configured frequencies (and the reference frequency), one and two
  gust generators, plus the same on the linear plant;
- ``airspeed_spectra``: the training chirp at every model airspeed (30/40/50 m/s), H1 attenuation spectra;
- ``rate_limit_injection``: the flap rate limit cut during a harmonic gust at the reference frequency.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pipeline.settings import FlowConfig, GustConfig, VerifyConfig
from pipeline.verification import scenarios


def comparison_verify_settings(verify: VerifyConfig, harmonic_frequencies_hz) -> VerifyConfig:
    """The typed ``verify`` group with the harmonic scenario restricted to ``harmonic_frequencies_hz`` [Hz] (the
    rest unchanged)."""
    harmonic = dataclasses.replace(verify.harmonic, frequencies_hz=[float(f) for f in harmonic_frequencies_hz])
    return dataclasses.replace(verify, harmonic=harmonic)


def run_verification_scenarios(name: str, controller, models: dict, plant, flow: FlowConfig, gust: GustConfig,
                               verify: VerifyConfig, reference_hz: float | None = None) -> tuple[dict, dict]:
    """Run one controller through the comparison scenarios.

    ``models``: ASE models by airspeed [m/s]; ``plant``: a nonlinear
    :class:`~pipeline.sim.implementation.ImplementationPlant`; ``flow``, ``gust``, ``verify``: the typed groups
    (``verify`` as returned by :func:`comparison_verify_settings`); ``reference_hz``: the reference frequency [Hz]
    (default: from the nominal model). Returns ``(metrics, datasets)``: flat JSON-ready metrics (the scenario
    functions' keys) and the xarray datasets by scenario name (``airspeeds`` holds the attenuation spectra).
    """
    s = scenarios.Scenario(models=models, policies={name: controller}, plant=plant, nominal_set=name, flow=flow, gust=gust,
                           verify=verify,
                           reference=reference_hz)
    metrics, datasets = {}, {}
    for key, scenario in (("harmonic", scenarios.harmonic_sweep), ("airspeeds", scenarios.airspeed_spectra),
                          ("rate_limit", scenarios.rate_limit_injection)):
        ds, m = scenario(s)
        datasets[key] = ds
        metrics.update(m)
    return {k: _finite_or_none(v) for k, v in metrics.items()}, datasets


def _finite_or_none(value):
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    value = float(value)
    return value if np.isfinite(value) else None
