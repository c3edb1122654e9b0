"""Every controller in the virtual wind tunnel: harmonic sweeps on the truth plant, processed like the campaign.

The tunnel is the ``windtunnel`` stage's (:mod:`pipeline.windtunnel.virtual`): the perturbed truth plant of
:func:`~pipeline.windtunnel.virtual.build_truth_model` (stiffness, damping, spanwise gust factor), the gust
generators' amplitude law and run-to-run scatter, the data acquisition with its sample rate and noise, and the
nominal Table 1 actuator chain with the accelerometer delay and noise. The runs are planned with
:func:`~pipeline.windtunnel.virtual.sweep_runs` and recorded by :func:`~pipeline.windtunnel.virtual.run_campaign`;
each record goes through the campaign's processing (:func:`pipeline.windtunnel.comparison.harmonic_run_values`:
steady peak-to-peak of :mod:`pipeline.sim.peak_to_peak`, mean over repeats).

Seeds: the GLA-off runs draw from the stream ``[seed, 0]``, the runs of every controller from a fresh stream
``[seed, 1]``, so every controller meets exactly the same gust amplitudes, phases and scatter at every test
point (and the same DAQ noise where the records have the same shape).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import xarray as xr

from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import ASEModel
from pipeline.io.errors import ConfigError
from pipeline.settings import ActuatorsConfig, GustConfig, WindtunnelConfig
from pipeline.settings.comparison import TunnelSweepConfig
from pipeline.sim.peak_to_peak import reduction_pct
from pipeline.windtunnel.campaign import NO_CONTROLLER
from pipeline.windtunnel.comparison import CLOSED, OPEN, harmonic_run_values, reduction_at, sweep_statistics
from pipeline.windtunnel.virtual import (DataAcquisition, GustGenerators, nonlinear_block_factories, run_campaign,
                                         sweep_runs)

OPEN_LOOP_STREAM, CONTROLLER_STREAM = 0, 1


@dataclass(frozen=True)
class VirtualTunnel:
    """The tunnel's plant and instruments; ``actuator_params`` are the Table 1 blocks, ``actuators_cfg`` the
    typed ``actuators`` group (accelerometer delay and noise)."""

    truth: ASEModel
    gusts: GustGenerators
    daq: DataAcquisition
    actuator_params: object
    actuators_cfg: ActuatorsConfig
    airspeed_ms: float
    seed: int

    def record(self, controllers: Mapping[str, object], plan, stream: int):
        """Record ``plan`` with ``controllers`` from the random stream ``[seed, stream]``."""
        rng = np.random.default_rng([self.seed, stream])
        make_actuators, make_sensors = nonlinear_block_factories(self.actuator_params, self.actuators_cfg,
                                                                 self.truth.dt, rng)
        return run_campaign(self.truth, controllers, plan, self.gusts, self.daq, self.airspeed_ms, rng,
                            make_actuators, make_sensors)


def _plan(sweep: TunnelSweepConfig, label: str, reference_hz: float) -> list:
    return [run for g in sweep.generators for run in sweep_runs(sweep, label, int(g), reference_hz)]


def tunnel_sweeps(tunnel: VirtualTunnel, controllers: Mapping[str, object], sweep: TunnelSweepConfig,
                  transient_s: float, reference_hz: float) -> tuple[xr.Dataset, dict[str, dict]]:
    """Harmonic sweeps of the typed ``controllers.tunnel`` group ``sweep`` (``generators``, ``frequencies_hz``,
    repeats, ``record_s``) with GLA off and with every controller (``reference_hz`` added to the frequencies);
    returns the sweep dataset and per controller the metrics at ``reference_hz``.

    Dataset: ``wrbm_p2p_mean``, ``wrbm_p2p_std`` (controller, generators, frequency) and the GLA-off
    ``wrbm_p2p_open_mean``/``_std`` (generators, frequency) [N m], ``wrbm_reduction_pct`` (controller,
    generators, frequency). Metrics (:mod:`pipeline.io.metric_keys`): ``tunnel_wrbm_reduction_pct_<f>hz_<g>gen``
    and the open/closed peak-to-peak behind it, ``tunnel_wrbm_p2p_{open,closed}_nm_<f>hz_<g>gen``.
    """
    open_runs = tunnel.record({}, _plan(sweep, NO_CONTROLLER, reference_hz), OPEN_LOOP_STREAM)
    open_values, problems = harmonic_run_values(open_runs, transient_s)
    names = list(controllers)
    stats, metrics = [], {}
    for name in names:
        runs = tunnel.record({name: controllers[name]}, _plan(sweep, name, reference_hz), CONTROLLER_STREAM)
        closed_values, more = harmonic_run_values(runs, transient_s)
        problems += more
        s = sweep_statistics(open_values + closed_values)
        stats.append(s)
        metrics[name] = {}
        for g in s.generators.values:
            point = reduction_at(s, int(g), reference_hz)
            if point:
                metrics[name][keys.wrbm_reduction(reference_hz, int(g), source="tunnel")] = point["reduction_pct"]
                metrics[name][keys.wrbm_p2p("open", reference_hz, int(g), source="tunnel")] = point["open_nm"]
                metrics[name][keys.wrbm_p2p("closed", reference_hz, int(g), source="tunnel")] = point["closed_nm"]
    if problems:
        raise ConfigError("controllers.tunnel", "record_s", "records with a steady part after transient_s",
                          "; ".join(problems))
    closed = xr.concat([s.sel(loop=CLOSED, drop=True) for s in stats], dim="controller")
    open_ = stats[0].sel(loop=OPEN, drop=True)
    reduction = reduction_pct(open_.wrbm_p2p_mean, closed.wrbm_p2p_mean)
    ds = xr.Dataset(
        {"wrbm_p2p_mean": closed.wrbm_p2p_mean.assign_attrs(
            units="N m", description="steady peak-to-peak WRBM, mean over repeats, GLA on"),
         "wrbm_p2p_std": closed.wrbm_p2p_std.assign_attrs(units="N m", description="sample std over repeats"),
         "wrbm_p2p_open_mean": open_.wrbm_p2p_mean.assign_attrs(units="N m", description="the same, GLA off"),
         "wrbm_p2p_open_std": open_.wrbm_p2p_std.assign_attrs(units="N m", description="the same, GLA off"),
         "wrbm_reduction_pct": reduction.assign_attrs(units="%", description="1 - closed / open, in percent")},
        coords={"controller": ("controller", names, {"units": "1"})})
    ds["generators"].attrs["units"] = "1"
    return ds, metrics


def tunnel_from_config(windtunnel: WindtunnelConfig, gust: GustConfig, actuators: ActuatorsConfig, seed: int,
                       model: ASEModel, raw_matrices, reference_hz: float) -> tuple[VirtualTunnel, dict]:
    """The ``windtunnel`` stage's tunnel on ``model`` (its airspeed), seeded by ``seed``
    (``controllers.tunnel.seed``), its generators calibrated at ``reference_hz`` [Hz], from the typed
    ``windtunnel``, ``gust`` and ``actuators`` groups; ``raw_matrices``: the raw-matrix file of the truth model.
    Also returns the record of the perturbations (as stored in a campaign file)."""
    from pipeline.sim.actuators import ActuatorParams
    from pipeline.windtunnel.virtual import build_truth_model, tunnel_generators_and_daq

    truth, perturbations = build_truth_model(model, windtunnel, raw_matrices)
    gusts, daq = tunnel_generators_and_daq(windtunnel, gust, reference_hz)
    tunnel = VirtualTunnel(truth=truth, gusts=gusts, daq=daq, actuator_params=ActuatorParams.from_config(actuators),
                           actuators_cfg=actuators, airspeed_ms=float(model.airspeed),
                           seed=int(seed))
    return tunnel, perturbations
