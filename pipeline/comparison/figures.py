"""Overlay figures of every controller (PNG, Agg backend): SAC policies solid, baselines dashed, same colour
per controller in every figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.baselines.figures import pyplot, save_png


def _styles(names, kinds) -> dict[str, dict]:
    plt = pyplot()
    colours = plt.get_cmap("tab20").colors
    return {n: {"color": colours[i % len(colours)], "ls": "-" if k == "sac" else "--",
                "lw": 1.6 if k == "sac" else 1.2} for i, (n, k) in enumerate(zip(names, kinds))}


def chirp_attenuation_overlay(chirp: xr.Dataset, kinds, airspeed_ms: float, target: Path) -> None:
    """Closed/open WRBM over the chirp at ``airspeed_ms``, one line per controller (frequencies below the
    coherence threshold left out, as for the spectrum extremes)."""
    plt = pyplot()
    names = list(chirp.controller.values)
    styles = _styles(names, kinds)
    sel = chirp.sel(airspeed=airspeed_ms)
    threshold = float(chirp.attrs.get("min_coherence", 0.0))
    fig, ax = plt.subplots(figsize=(9, 5))
    for name in names:
        row = sel.sel(controller=name)
        coherent = (row.coherence_closed >= threshold) & (sel.coherence_open >= threshold)
        ax.plot(sel.frequency, row.wrbm_attenuation.where(coherent), label=name, **styles[name])
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("closed / open WRBM [dB]")
    ax.set_title(f"WRBM attenuation over the training chirp, {airspeed_ms:g} m/s, nonlinear plant "
                 "(SAC solid, baselines dashed)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_png(fig, target)
    plt.close(fig)


def reduction_bars(table: xr.Dataset, target: Path) -> None:
    """WRBM reduction at the reference frequency per controller, one bar per scenario case."""
    plt = pyplot()
    names = list(table.controller.values)
    cases = list(table.case.values)
    width = 0.8 / len(cases)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * len(names)), 4.8))
    for i, case in enumerate(cases):
        ax.bar(x + (i - (len(cases) - 1) / 2) * width, table.wrbm_reduction_pct.sel(case=case), width,
               label=case.replace("_", ", "))
    ax.set_xticks(x, [f"{n}\n({k})" for n, k in zip(names, table.kind.values)], rotation=45, ha="right",
                  fontsize=7)
    ax.set_ylabel("WRBM reduction [%]")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_title("WRBM reduction, harmonic gust at the reference frequency: linear / nonlinear plant / "
                 "virtual tunnel")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncol=len(cases))
    fig.tight_layout()
    save_png(fig, target)
    plt.close(fig)


def one_minus_cos_overlay(one_minus_cos: xr.Dataset, kinds, gradient_m: float, target: Path) -> None:
    """WRBM time history of the 1-cos gust of gradient ``gradient_m`` as small multiples: one panel per
    controller (SAC policies first, then the baselines), each against the same open-loop response, on shared
    axes -- twelve overlaid lines could not be told apart."""
    plt = pyplot()
    names = list(one_minus_cos.controller.values)
    order = [n for n, k in zip(names, kinds) if k == "sac"] + [n for n, k in zip(names, kinds) if k != "sac"]
    kind_of = dict(zip(names, kinds))
    sel = one_minus_cos.sel(gradient=gradient_m)
    n_cols = min(4, len(order))
    n_rows = -(-len(order) // n_cols)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(2.6 * n_cols + 0.6, 2.0 * n_rows + 0.8), sharex=True,
                             sharey=True, squeeze=False)
    for ax, name in zip(axes.flat, order):
        ax.plot(sel.time, sel.wrbm_open, color="0.6", lw=1.0, label="open loop")
        ax.plot(sel.time, sel.wrbm.sel(controller=name), color="C0" if kind_of[name] == "sac" else "C1", lw=1.2,
                label="closed loop")
        ax.set_title(f"{name} ({'SAC' if kind_of[name] == 'sac' else 'baseline'})", fontsize=8)
    for ax in axes.flat[len(order):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("root bending moment [N m]")
    axes.flat[0].legend(loc="best")
    fig.suptitle(f"1-cos gust of gradient H = {gradient_m:g} m on the nonlinear plant: open loop (grey) and each "
                 "controller")
    fig.tight_layout()
    save_png(fig, target)
    plt.close(fig)


def tunnel_sweep_overlay(tunnel: xr.Dataset, kinds, target: Path) -> None:
    """Virtual-tunnel harmonic sweeps, one panel per generator count: GLA off and every controller
    (mean peak-to-peak WRBM over repeats, error bars = standard deviation)."""
    plt = pyplot()
    names = list(tunnel.controller.values)
    styles = _styles(names, kinds)
    gens = list(tunnel.generators.values)
    fig, axes = plt.subplots(1, len(gens), figsize=(6 * len(gens), 4.8), sharey=True, squeeze=False)
    for ax, g in zip(axes[0], gens):
        sel = tunnel.sel(generators=g)
        ax.errorbar(sel.frequency, sel.wrbm_p2p_open_mean, yerr=sel.wrbm_p2p_open_std, color="k", lw=2.2,
                    capsize=2, label="GLA off")
        for name in names:
            row = sel.sel(controller=name)
            ax.errorbar(sel.frequency, row.wrbm_p2p_mean, yerr=row.wrbm_p2p_std, capsize=2, label=name,
                        **styles[name])
        ax.set_xlabel("excitation frequency [Hz]")
        ax.set_title(f"virtual wind tunnel, {g} generator{'s' if g > 1 else ''}")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("peak-to-peak WRBM [N m]")
    axes[0][-1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_png(fig, target)
    plt.close(fig)


def reduction_margin_front(sweeps: dict[str, list[dict]], checkpoints: list[dict], phase_margin_min_deg: float,
                           reduction_min_pct: float, target: Path) -> None:
    """The reduction-margin front on the implementation loop: each linear design scaled along its gain sweep
    (line, the unscaled design ringed), every SAC checkpoint of every seed (dots, filled where it passes the
    gates), and the deployment targets (PM, reduction) as dashed lines. Unstable points are left out."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 5.5))
    plotted = 0
    for name, rows in sweeps.items():
        pts = [(r["phase_margin_deg_min"], r["wrbm_reduction_pct"], r["gain_factor"]) for r in rows
               if r["phase_margin_deg_min"] is not None and np.isfinite(r["phase_margin_deg_min"])]
        if not pts:
            continue
        pm, red, factor = map(np.array, zip(*pts))
        line, = ax.plot(np.minimum(pm, 120.0), red, "-", marker=".", lw=1, label=name)
        at_one = factor == 1.0
        ax.plot(np.minimum(pm[at_one], 120.0), red[at_one], "o", mfc="none", ms=10, color=line.get_color())
        plotted += len(pts)
    stable = [c for c in checkpoints if c["phase_margin_deg_min"] is not None and c["wrbm_reduction_pct"] is not None]
    if stable:
        for passing, style in ((False, dict(mfc="none")), (True, {})):
            sel = [c for c in stable if c["passes_gates"] is passing]
            if sel:
                ax.plot([min(c["phase_margin_deg_min"], 120.0) for c in sel], [c["wrbm_reduction_pct"] for c in sel],
                        "s", color="k", ms=5, label=f"SAC checkpoints{' (pass the gates)' if passing else ''}",
                        **style)
        plotted += len(stable)
    unstable = len(checkpoints) - len(stable)
    ax.axvline(phase_margin_min_deg, color="r", ls="--", lw=0.8)
    ax.axhline(reduction_min_pct, color="r", ls="--", lw=0.8)
    ax.set_xlabel("smallest phase margin over the envelope, implementation loop [deg] (capped at 120)")
    ax.set_ylabel("WRBM reduction at the reference frequency [%]")
    ax.set_title(f"reduction-margin front (unstable points omitted: {unstable} SAC checkpoints)")
    if plotted == 0:
        ax.text(0.5, 0.5, "no design is stable on the implementation loop", transform=ax.transAxes, ha="center")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    save_png(fig, target)
