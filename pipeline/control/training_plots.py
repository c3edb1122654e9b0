"""Training figures: statistics per episode (paper Fig. 5), trajectories over training (Fig. 6), attenuation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.plotting import pyplot, save_figure

plt = pyplot()   # Agg backend, the project's style (pipeline.plotting)


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path)


def plot_training_statistics(history: list[dict], path: Path, title: str) -> Path:
    """Episode and moving-average reward, Q0, and the episode's maximum peak-to-peak WRBM and acc_5a."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ep = np.array([h["episode"] for h in history])
    axes[0].plot(ep, [h["reward"] for h in history], color="0.6", lw=0.8, label="episode reward")
    axes[0].plot(ep, [h["reward_moving_average"] for h in history], color="C0", label="moving average")
    axes[0].set_ylabel("reward [-]")
    axes[0].legend(loc="lower right")
    axes[1].plot(ep, [h["q0"] for h in history], color="C1")
    axes[1].set_ylabel("Q0 [-]")
    axes[2].plot(ep, [h["wrbm_p2p"] for h in history], color="C2", label="WRBM [N m]")
    twin = axes[2].twinx()
    twin.plot(ep, [h["acc_5a_p2p"] for h in history], color="C3", label="acc 5a [m/s^2]")
    axes[2].set_ylabel("max p2p WRBM [N m]", color="C2")
    twin.set_ylabel("max p2p acc 5a [m/s^2]", color="C3")
    axes[2].set_xlabel("complete episode")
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
