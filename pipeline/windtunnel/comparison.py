"""Simulation versus experiment for a harmonic-gust campaign: per-run values, repeat statistics, agreement.

Pure functions on :class:`~pipeline.windtunnel.campaign.CampaignRun` lists and plain arrays; the stage
(:mod:`pipeline.windtunnel.compare`) does the I/O. A *test point* is one (generator count, controller,
excitation frequency) of the harmonic sweep; repeats of a test point are averaged (mean, sample standard
deviation), never runs of different test points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from pipeline.windtunnel.campaign import NO_CONTROLLER, CampaignRun
from pipeline.sim.peak_to_peak import RepeatStatistics, interval_peak_to_peak, reduction_pct, steady_peak_to_peak

OPEN, CLOSED = "open", "closed"


@dataclass(frozen=True)
class RunValue:
    """Steady peak-to-peak WRBM of one harmonic run [N m]."""

    run_id: str
    generators: int
    loop: str  # "open" | "closed"
    controller: str
    frequency_hz: float
    repeat: int
    wrbm_p2p: float


def harmonic_run_values(runs: list[CampaignRun], transient_s: float) -> tuple[list[RunValue], list[str]]:
    """Peak-to-peak WRBM of every harmonic run; runs too short to hold a steady part are reported, not used."""
    values, problems = [], []
    for run in runs:
        if run.meta.kind != "harmonic":
            continue
        try:
            p2p = steady_peak_to_peak(run.signals["Mx"], run.meta.sample_rate_hz, run.meta.frequency_hz,
                                      transient_s=transient_s)
        except ValueError as err:
            problems.append(f"{run.run_id}: {err}")
            continue
        values.append(RunValue(run.run_id, run.meta.generators, CLOSED if run.meta.gla_active else OPEN,
                               run.meta.controller, run.meta.frequency_hz, run.meta.repeat, p2p))
    return values, problems


def sweep_statistics(values: list[RunValue], frequency_decimals: int = 3) -> xr.Dataset:
    """Mean, standard deviation and count of the peak-to-peak WRBM per test point.

    Returns a dataset with dims ``(generators, loop, frequency)``; test points without runs are NaN (count 0).
    Frequencies are grouped after rounding to ``frequency_decimals`` (DAQ settings are rarely exact floats).
    """
    gens = sorted({v.generators for v in values})
    freqs = sorted({round(v.frequency_hz, frequency_decimals) for v in values})
    loops = [OPEN, CLOSED]
    shape = (len(gens), len(loops), len(freqs))
    mean, std, count = np.full(shape, np.nan), np.full(shape, np.nan), np.zeros(shape, dtype=int)
    groups: dict[tuple, list[float]] = {}
    for v in values:
        key = (gens.index(v.generators), loops.index(v.loop), freqs.index(round(v.frequency_hz, frequency_decimals)))
        groups.setdefault(key, []).append(v.wrbm_p2p)
    for key, group in groups.items():
        stats = RepeatStatistics.of(group)
        mean[key], std[key], count[key] = stats.mean, stats.std, stats.n
    return xr.Dataset(
        {"wrbm_p2p_mean": (("generators", "loop", "frequency"), mean, {"units": "N m"}),
         "wrbm_p2p_std": (("generators", "loop", "frequency"), std,
                          {"units": "N m", "description": "sample standard deviation over repeats (ddof=1)"}),
         "n_repeats": (("generators", "loop", "frequency"), count)},
        coords={"generators": gens, "loop": loops, "frequency": ("frequency", freqs, {"units": "Hz"})},
    )


def agreement(sim: xr.DataArray, exp: xr.DataArray, band_hz: tuple[float, float]) -> dict[str, float]:
    """Agreement of simulated and measured peak-to-peak curves over the common test points.

    ``sim`` and ``exp`` have dims ``(generators, loop, frequency)``. Returns the RMS error [N m] per loop
    (``open``, ``closed``, over generators and frequencies) and the mean absolute relative error [%] inside
    and outside the resonance band ``band_hz``.
    """
    sim, exp = xr.align(sim, exp, join="inner")
    error = sim - exp
    valid = np.isfinite(error)
    out: dict[str, float] = {}
    for loop in (OPEN, CLOSED):
        e = error.sel(loop=loop).values[valid.sel(loop=loop).values]
        out[f"rms_error_nm_{loop}"] = float(np.sqrt(np.mean(e**2))) if e.size else float("nan")
    rel = np.abs(error / exp) * 100
    in_band = (exp.frequency >= band_hz[0]) & (exp.frequency <= band_hz[1])
    for name, mask in (("resonance", in_band), ("off_resonance", ~in_band)):
        r = rel.where(mask).values
        r = r[np.isfinite(r)]
        out[f"mean_abs_error_pct_{name}"] = float(np.mean(r)) if r.size else float("nan")
    return out


def repeatability(stats: xr.Dataset) -> dict[str, float]:
    """Largest standard deviation relative to the mean over test points with at least two repeats."""
    rel = (stats.wrbm_p2p_std / stats.wrbm_p2p_mean).where(stats.n_repeats >= 2)
    if not np.any(np.isfinite(rel.values)):
        return {"max_rel_std": float("nan")}
    where = rel.where(rel == rel.max(), drop=True)
    return {"max_rel_std": float(rel.max()),
            "at_generators": int(where.generators.values[0]), "at_loop": str(where.loop.values[0]),
            "at_frequency_hz": float(where.frequency.values[0])}


def reduction_at(stats: xr.Dataset, generators: int, frequency_hz: float, tol_hz: float = 0.05) -> dict:
    """Open, closed peak-to-peak [N m] and reduction [%] at the test point nearest ``frequency_hz``."""
    if generators not in stats.generators.values:
        return {}
    sub = stats.sel(generators=generators)
    i = int(np.argmin(np.abs(sub.frequency.values - frequency_hz)))
    if abs(sub.frequency.values[i] - frequency_hz) > tol_hz:
        return {}
    point = sub.isel(frequency=i)
    open_, closed = float(point.wrbm_p2p_mean.sel(loop=OPEN)), float(point.wrbm_p2p_mean.sel(loop=CLOSED))
    return {"frequency_hz": float(sub.frequency.values[i]), "open_nm": open_, "closed_nm": closed,
            "reduction_pct": float(reduction_pct(open_, closed))}


def phase_peak_to_peak(run: CampaignRun, signal: str = "Mx", settle_s: float = 1.0) -> list[dict]:
    """Median per-cycle peak-to-peak of ``signal`` in each phase of a run with a schedule.

    Phases are delimited by every schedule entry (controller switches and events such as a rate-limit
    injection); the first ``settle_s`` of each phase is skipped. Returns one dict per phase.
    """
    t = run.time
    starts = sorted({0.0} | {float(e["t_s"]) for e in run.meta.schedule})
    ends = starts[1:] + [float(t[-1]) + 1.0 / run.meta.sample_rate_hz]
    active, notes, out = NO_CONTROLLER, [], []
    events = sorted(run.meta.schedule, key=lambda e: e["t_s"])
    for start, end in zip(starts, ends):
        for e in events:
            if abs(float(e["t_s"]) - start) < 1e-9:
                if "controller" in e:
                    active = e["controller"]
                if e.get("event"):
                    notes.append(f"{e['event']} {e.get('flap', '')} {e.get('rate_limit_degs', '')}".strip())
        try:
            p2p = interval_peak_to_peak(t, run.signals[signal], run.meta.frequency_hz, start, end, settle_s)
        except ValueError:
            p2p = float("nan")
        out.append({"t_start_s": start, "t_end_s": end, "controller": active, "events": list(notes),
                    f"{signal}_p2p": p2p})
    return out
