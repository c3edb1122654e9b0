"""Outputs of the ``identify`` stage: fitted-curve datasets, accuracy metrics and the Fig. 2-style figure."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from pipeline.settings.actuators import AcceptanceConfig
from pipeline.settings.chain import CHAIN
from pipeline.sim.actuator_records import simulate_actuators
from pipeline.sim.actuators import ActuatorParams
from pipeline.actuators.identification import FlapIdentification, frf_model
from pipeline.actuators.rig_format import RigRecord

METRIC_PARAMETERS = tuple((e.label, e.param, e.from_si, e.tolerance) for e in CHAIN)
"""Per element of the chain's table: metric label, parameter key, factor from SI to the label's unit, kind of
error bound (``rel`` or ``abs``; a zero truth has no relative error, see :func:`accuracy_metrics`)."""
_DOWNSAMPLE = 10  # fitted time histories are stored at a tenth of the rig rate


def model_params(result: FlapIdentification) -> ActuatorParams:
    return ActuatorParams(**{key: np.array([value]) for key, value in result.params.items()}, flaps=(result.flap,))


def model_response(record: RigRecord, result: FlapIdentification, test: str) -> np.ndarray:
    """Deflection the identified model predicts for a test's command, ``(n_t,)`` [rad].

    The identified parameters, whichever elements :data:`~pipeline.settings.chain.CHAIN` has, pass the command
    through the chain (:func:`~pipeline.sim.actuator_records.simulate_actuators`); the static test's fitted zero
    (the deflection at zero command) is added where the chain does not give it itself -- all of it while no
    element models a zero offset, nothing once one does (the chain's zero is then the fitted one).
    """
    rig_test = record.tests[test]
    dt = float(rig_test.time[1] - rig_test.time[0])
    params = model_params(result)
    chain_zero = float(simulate_actuators(np.zeros((1, 1)), params, dt)[0, 0])
    return simulate_actuators(rig_test.command[:, None], params, dt)[:, 0] + (result.static.offset_rad - chain_zero)


def fit_datasets(record: RigRecord, result: FlapIdentification, sensor: str) -> dict[str, xr.Dataset]:
    """Measured vs. fitted curves of one flap, one dataset per test (angles rad)."""
    frf = result.frf
    fitted = frf_model(frf["frequency_hz"], frf["command_amplitude"], result.params["time_constant_s"],
                       result.diagnostics["frf_delay_s"], result.params["scaling"], result.params["backlash_rad"])
    rad = {"units": "rad"}
    datasets = {"frf": xr.Dataset(
        {"measured_gain": ("frequency", np.abs(frf["response"]), {"units": "1"}),
         "measured_phase": ("frequency", np.unwrap(np.angle(frf["response"])), rad),
         "fitted_gain": ("frequency", np.abs(fitted), {"units": "1"}),
         "fitted_phase": ("frequency", np.unwrap(np.angle(fitted)), rad),
         "command_amplitude": ("frequency", frf["command_amplitude"], rad)},
        coords={"frequency": ("frequency", frf["frequency_hz"], {"units": "Hz"})})}
    levels = result.static.levels
    datasets["static"] = xr.Dataset(
        {"command": ("level", levels["command"], rad), "measured": ("level", levels["deflection"], rad),
         "hall": ("level", levels["hall"], rad), "fitted": ("level", levels["fitted"], rad),
         "direction": ("level", levels["direction"], {"units": "1", "long_name": "+1 approached moving up"}),
         "used_in_linear_fit": ("level", levels["linear"].astype(np.int8), {"units": "1"})})
    for test in ("step", "cyclic"):
        rig_test = record.tests[test]
        keep = slice(None, None, _DOWNSAMPLE)
        datasets[test] = xr.Dataset(
            {"command": ("time", rig_test.command[keep], rad),
             "measured": ("time", getattr(rig_test, sensor)[keep], rad),
             "fitted": ("time", model_response(record, result, test)[keep], rad)},
            coords={"time": ("time", rig_test.time[keep], {"units": "s"})})
    for dataset in datasets.values():
        dataset.attrs.update(flap=record.flap, source=record.source, deflection_sensor=sensor)
    return datasets


def write_fits(path: str | Path, per_flap: dict[str, dict[str, xr.Dataset]], attrs: dict[str, Any]) -> None:
    """All flaps' fit datasets in one netCDF file, groups ``<flap>/<test>``, atomically."""
    from pipeline.io.atomic import atomic_path

    from pipeline.io.cf import PROJECT_ATTRS, with_cf_attributes

    with atomic_path(path) as tmp:
        xr.Dataset(attrs={**attrs, **PROJECT_ATTRS}).to_netcdf(tmp, mode="w", engine="netcdf4")
        for flap, datasets in per_flap.items():
            for test, dataset in datasets.items():
                with_cf_attributes(dataset).to_netcdf(tmp, mode="a", group=f"{flap}/{test}", engine="netcdf4")


def accuracy_metrics(result: FlapIdentification, truth: dict[str, float] | None,
                     bounds: AcceptanceConfig) -> dict[str, Any]:
    """Identified values (display units); with synthetic truth also true values, errors and bound checks."""
    out: dict[str, Any] = {}
    for label, key, factor, kind in METRIC_PARAMETERS:
        entry: dict[str, Any] = {"identified": result.params[key] * factor}
        if truth is not None and key in truth:
            true = truth[key] * factor
            error = entry["identified"] - true
            bound = float(getattr(bounds, label))
            # A zero truth (a rig without backlash, an element off) has no relative error (null in the metrics),
            # and a relative bound of it passes only an exact value (the limit of |error| <= bound * |true|).
            relative = error / true if true != 0 else None
            measured = relative if kind == "rel" else error
            within = abs(measured) <= bound if measured is not None else error == 0
            # "identified_minus_true", not "error": DVC reserves the key "error" in metrics files.
            entry.update(true=true, identified_minus_true=error, relative_error=relative, bound=bound,
                         bound_kind=kind, within_bound=bool(within))
        out[label] = entry
    out["frf_delay_s"] = result.diagnostics["frf_delay_s"]
    out["hall_gain"] = result.diagnostics["hall_gain"]
    if truth is not None and "hall_gain" in truth:
        out["hall_gain_true"] = truth["hall_gain"]
    return out


def plot_identification(record: RigRecord, result: FlapIdentification, datasets: dict[str, xr.Dataset],
                        target: str | Path) -> None:
    """Fig. 2-style summary: FRF gain and phase, static calibration, steps, backlash hysteresis."""
    from pipeline.plotting import pyplot, save_figure

    plt = pyplot()
    deg = 180.0 / math.pi
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    frf = datasets["frf"]
    ax = axes[0, 0]
    ax.semilogx(frf.frequency, 20 * np.log10(frf.measured_gain), "o", label="measured")
    ax.semilogx(frf.frequency, 20 * np.log10(frf.fitted_gain), "-", label="fit")
    ax.set(xlabel="frequency [Hz]", ylabel="gain [dB]", title="FRF command -> deflection")
    ax.legend()
    ax = axes[1, 0]
    ax.semilogx(frf.frequency, frf.measured_phase * deg, "o", label="measured")
    ax.semilogx(frf.frequency, frf.fitted_phase * deg, "-", label="fit")
    ax.set(xlabel="frequency [Hz]", ylabel="phase [deg]")
    static = datasets["static"]
    ax = axes[0, 1]
    ax.plot(static.command * deg, static.measured * deg, "o", ms=4, label="laser")
    ax.plot(static.command * deg, static.hall * deg, "x", ms=4, label="Hall")
    order = np.argsort(static.command.values, kind="stable")
    ax.plot(static.command[order] * deg, static.fitted[order] * deg, "-", lw=1, label="fit")
    ax.set(xlabel="commanded deflection [deg]", ylabel="measured deflection [deg]", title="static calibration")
    ax.legend()
    ax = axes[0, 2]
    for step in result.steps:
        if abs(step.command_jump_rad) * deg < 5:
            continue
        rig_test = record.tests["step"]
        window = (rig_test.time >= step.step_time_s - 0.01) & (rig_test.time < step.step_time_s + 0.06)
        t_ms = (rig_test.time[window] - step.step_time_s) * 1e3
        ax.plot(t_ms, getattr(rig_test, datasets["step"].attrs["deflection_sensor"])[window] * deg, lw=1)
    ax.axvline(result.params["dead_time_s"] * 1e3, color="k", ls="--", lw=0.8, label="dead time")
    ax.set(xlabel="time after the step [ms]", ylabel="flap deflection [deg]", title="steps (rate limit, dead time)")
    ax.legend()
    step_data = datasets["step"]
    ax = axes[1, 1]
    ax.plot(step_data.time, step_data.measured * deg, lw=0.8, label="measured")
    ax.plot(step_data.time, step_data.fitted * deg, lw=0.8, ls="--", label="identified model")
    ax.set(xlabel="time [s]", ylabel="flap deflection [deg]", title="step test, whole record")
    ax.legend()
    cyclic = datasets["cyclic"]
    ax = axes[1, 2]
    ax.plot(cyclic.command * deg, cyclic.measured * deg, ".", ms=1, label="measured")
    ax.plot(cyclic.command * deg, cyclic.fitted * deg, "-", lw=0.8, label="identified model")
    ax.set(xlabel="commanded deflection [deg]", ylabel="measured deflection [deg]", title="cyclic test (backlash)")
    ax.legend()
    p = result.params
    fig.suptitle(f"{record.flap} ({record.source}): tau = {p['time_constant_s'] * 1e3:.2f} ms, "
                 f"dead time = {p['dead_time_s'] * 1e3:.2f} ms, limit = +/-{p['position_limit_rad'] * deg:.2f} deg, "
                 f"rate = {p['rate_limit_rads'] * deg:.0f} deg/s, backlash = {p['backlash_rad'] * deg:.2f} deg, "
                 f"scaling = {p['scaling']:.4f}")
    fig.tight_layout()
    save_figure(fig, target)
