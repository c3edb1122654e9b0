"""Training figures: the training curve per seed (paper Fig. 5), trajectories over training (Fig. 6), attenuation."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pipeline.plotting import pyplot, save_figure

plt = pyplot()   # Agg backend, the project's style (pipeline.plotting)


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path)


def plot_training_statistics(histories: Mapping[int, list[dict]], exported_seed: int, path: Path,
                             title: str) -> Path:
    """The training curve of every seed (paper Fig. 5): reward per episode's worth of collected steps with its
    moving average, Q0, and the peak-to-peak WRBM and acc_5a, each as the seeds' median with their range (band)
    and the exported seed's curve. ``histories``: seed -> ``TrainingRun.history``. Refuses an empty curve."""
    from pipeline.control.seeds import curve_band

    if not histories or any(len(h) == 0 for h in histories.values()):
        empty = [seed for seed, h in histories.items() if not h] if histories else "all"
        raise ValueError(f"{path.name}: no training-curve point for seeds {empty} (a training shorter than one "
                         f"episode's worth of steps?)")
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    panels = [("reward", "reward per episode [-]"), ("reward_moving_average", "moving average [-]"),
              ("q0", "Q0 [-]"), ("wrbm_p2p", "p2p WRBM [N m]")]
    exported = histories[exported_seed]
    for ax, (key, label) in zip(axes, panels):
        curves = [[h[key] for h in history] for history in histories.values()]
        median, low, high = curve_band(curves)
        ep = np.arange(1, median.size + 1)
        if len(curves) > 1:
            ax.fill_between(ep, low, high, color="C0", alpha=0.2, lw=0, label=f"range of {len(curves)} seeds")
            ax.plot(ep, median, color="C0", label="median over seeds")
        ax.plot([h["episode"] for h in exported], [h[key] for h in exported], color="C3", lw=1.0,
                label=f"exported seed {exported_seed}")
        ax.set_ylabel(label)
    axes[0].legend(loc="lower right", fontsize="small")
    twin = axes[3].twinx()
    twin.plot([h["episode"] for h in exported], [h["acc_5a_p2p"] for h in exported], color="C2", lw=0.8,
              ls="--", label="acc 5a, exported seed")
    twin.set_ylabel("p2p acc 5a [m/s^2]", color="C2")
    axes[3].set_xlabel("episode (one episode's worth of collected steps over the copies)")
    axes[0].set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_state_trajectories(checkpoints: list[dict], path: Path, title: str) -> Path:
    """WRBM and acc_5a over the training chirp for the deterministic policy at each checkpoint (Fig. 6): one
    colour per checkpoint on a colour ramp (viridis: dark = early, yellow = late) with a colour bar in millions of
    environment steps."""
    import matplotlib as mpl

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    steps = np.array([c["env_steps"] for c in checkpoints], dtype=float) / 1e6
    norm = mpl.colors.Normalize(vmin=0.0, vmax=float(steps.max()) if steps.size else 1.0)
    cmap = mpl.colormaps["viridis"]
    for c, s in zip(checkpoints, steps):
        axes[0].plot(c["time"], c["wrbm"], color=cmap(norm(s)), lw=0.7)
        axes[1].plot(c["time"], c["acc_5a"], color=cmap(norm(s)), lw=0.7)
    axes[0].set_ylabel("root bending moment [N m]")
    axes[1].set_ylabel("acceleration at sensor 5a [m/s²]")
    axes[1].set_xlabel("time in the training chirp [s]")
    axes[0].set_title(f"{title}: deterministic policy at each checkpoint")
    fig.tight_layout()
    bar = fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=list(axes), pad=0.02)
    bar.set_label("training progress [million environment steps]")
    return _save(fig, path)


def plot_attenuation(chirp, harmonic, path: Path, title: str) -> Path:
    """Chirp WRBM attenuation spectrum with the harmonic-gust result marked."""
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(chirp.frequency_hz, chirp.attenuation_db, color="C0")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.axvline(harmonic.frequency_hz, color="C3", ls="--", lw=0.8,
               label=f"{harmonic.frequency_hz:g} Hz harmonic: {harmonic.reduction_pct:.0f} % p2p reduction")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("WRBM attenuation [dB]")
    ax.set_title(f"{title}: max {chirp.max_attenuation_db:.1f} dB at {chirp.max_attenuation_frequency_hz:.1f} Hz")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)
