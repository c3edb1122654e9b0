"""Comparison figures of the baselines (PNG, Agg backend), for the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.io import metric_keys as keys


from pipeline.plotting import pyplot  # noqa: E402,F401  (the figures' pyplot, project style)


def save_png(fig, target: Path) -> None:
    """Write ``fig`` as PNG and SVG in the project's style (:func:`pipeline.plotting.save_figure`)."""
    from pipeline.plotting import save_figure

    save_figure(fig, target)


def plot_reduction_bars(entries: dict, reference_hz: float, target: Path) -> None:
    """WRBM reduction at the reference frequency per baseline: linear model (exact, per airspeed) and
    nonlinear verification plant (one and two generators, 30 m/s) where it was run."""
    plt = pyplot()
    names = list(entries)
    series = {}
    for e in entries[names[0]]["linear"]:
        v = e["airspeed_ms"]
        series[f"linear {v:g} m/s"] = [next(x for x in entries[n]["linear"] if x["airspeed_ms"] == v)
                                       ["wrbm_reduction_pct_at_reference"] for n in names]
    for g in (1, 2):
        key = keys.wrbm_reduction(reference_hz, g)
        values = [entries[n].get("verification", {}).get(key) for n in names]
        if any(v is not None for v in values):
            series[f"nonlinear, {g} generator{'s' if g > 1 else ''}"] = [np.nan if v is None else v for v in values]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    width = 0.8 / len(series)
    x = np.arange(len(names))
    for i, (label, values) in enumerate(series.items()):
        ax.bar(x + (i - (len(series) - 1) / 2) * width, values, width, label=label)
    ax.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(f"WRBM reduction at {reference_hz:g} Hz [%]")
    ax.axhline(50, color="k", lw=0.6, ls="--")
    ax.set_ylim(min(0.0, np.nanmin([min(v) for v in series.values()]) - 5), 100)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title("Baselines: peak-to-peak WRBM reduction, harmonic gust")
    fig.tight_layout()
    save_png(fig, target)
    plt.close(fig)


def plot_chirp_attenuation(spectra: dict, target: Path) -> None:
    """H1 chirp attenuation spectra (gust -> WRBM, closed / open) of every baseline on the nonlinear plant,
    one panel per airspeed. ``spectra``: datasets of :func:`pipeline.verification.scenarios.airspeed_spectra`."""
    plt = pyplot()
    first = next(iter(spectra.values()))
    speeds = first.airspeed.values
    fig, axes = plt.subplots(len(speeds), 1, figsize=(8, 2.6 * len(speeds)), sharex=True, squeeze=False)
    for ax, v in zip(axes[:, 0], speeds):
        for name, ds in spectra.items():
            ax.plot(ds.frequency, ds.wrbm_attenuation.sel(airspeed=v), lw=1, label=name)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel("closed / open [dB]")
        ax.set_title(f"{v:g} m/s, nonlinear verification plant, training chirp", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.tight_layout()
    save_png(fig, target)
    plt.close(fig)
