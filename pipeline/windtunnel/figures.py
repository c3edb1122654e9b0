"""Figures of the simulation-vs-experiment comparison (paper Figs. 12-15), matplotlib with the Agg backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.windtunnel.comparison import CLOSED, OPEN


def _pyplot():
    from pipeline.plotting import pyplot

    return pyplot()


def _save(fig, path: Path) -> None:
    from pipeline.plotting import save_figure

    save_figure(fig, path)


def sweep_figure(stats: xr.Dataset, sim: xr.DataArray, generators: int, paper: dict | None, path: Path,
                 source: str) -> None:
    """Mean peak-to-peak WRBM over frequency with repeat standard deviations (Fig. 12 / 13)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    sub = stats.sel(generators=generators)
    f = sub.frequency.values
    styles = {OPEN: ("tab:red", "GLA off"), CLOSED: ("tab:blue", "GLA on")}
    for loop, (colour, label) in styles.items():
        ax.errorbar(f, sub.wrbm_p2p_mean.sel(loop=loop), yerr=sub.wrbm_p2p_std.sel(loop=loop), fmt="o",
                    color=colour, capsize=3, label=f"experiment ({source}), {label}, mean +/- std")
        if generators in sim.generators.values:
            s = sim.sel(generators=generators, loop=loop)
            ax.plot(s.frequency, s, "-", color=colour, alpha=0.7, label=f"simulation, {label}")
    if paper:
        ax.plot([paper["frequency_hz"]] * 2, [paper["open_nm"], paper["closed_nm"]], "k*", markersize=10,
                label=f"paper's published values at {paper['frequency_hz']:g} Hz (not our data)")
    ax.set_xlabel("excitation frequency [Hz]")
    ax.set_ylabel("peak-to-peak WRBM [N m]")
    ax.set_title(f"Harmonic gust, {generators} gust generator{'s' if generators > 1 else ''}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    _save(fig, path)
    plt.close(fig)


def time_history_figure(histories: xr.Dataset, run_id: str, phases: list[dict], path: Path, title: str,
                        flaps: tuple[str, ...], show_rate: bool = False) -> None:
    """WRBM and flap deflections of one scheduled run, experiment and simulation (Fig. 14 / 15)."""
    plt = _pyplot()
    run = histories.sel(run=run_id)
    n_panels = 2 + int(show_rate)
    fig, axes = plt.subplots(n_panels, 1, figsize=(8, 2.4 * n_panels), sharex=True)
    t_exp = run.time.values
    axes[0].plot(t_exp, run.exp_Mx, color="tab:red", lw=0.6, label="experiment")
    axes[0].plot(run.sim_time, run.sim_Mx, color="k", lw=0.6, alpha=0.6, label="simulation")
    axes[0].set_ylabel("WRBM [N m]")
    for flap in flaps:
        axes[1].plot(t_exp, np.rad2deg(run[f"exp_{flap}"]), lw=0.6, label=flap)
    axes[1].set_ylabel("flap deflection [deg]")
    if show_rate:
        from scipy import signal as sps

        flap = flaps[-1]
        fs = 1.0 / float(np.median(np.diff(t_exp)))
        # Differentiating the noisy Hall-sensor signal needs a low-pass first (zero-phase, well above 8.6 Hz).
        smooth = sps.sosfiltfilt(sps.butter(2, min(60.0, 0.4 * fs), fs=fs, output="sos"),
                                 np.nan_to_num(run[f"exp_{flap}"].values))
        rate = np.rad2deg(np.gradient(smooth, t_exp))
        axes[2].plot(t_exp, rate, lw=0.5, color="tab:purple", label=f"{flap} rate (estimated, 60 Hz low-pass)")
        for phase in phases:
            for event in phase["events"]:
                limit = float(event.split()[-1]) if event.startswith("rate_limit") else None
                if limit:
                    axes[2].hlines([-limit, limit], phase["t_start_s"], phase["t_end_s"], colors="k",
                                   linestyles=":", label=f"injected rate limit {limit:g} deg/s")
        axes[2].set_ylabel("flap rate [deg/s]")
    for ax in axes:
        for phase in phases[1:]:
            ax.axvline(phase["t_start_s"], color="grey", ls="--", lw=0.8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for phase in phases:
        label = phase["controller"] + (" + " + ", ".join(phase["events"]) if phase["events"] else "")
        axes[0].text(phase["t_start_s"] + 0.2, axes[0].get_ylim()[1] * 0.9, label, fontsize=6)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    _save(fig, path)
    plt.close(fig)
