"""Figures of the verification scenarios (equivalents of paper Figs. 8-15), drawn from the scenario datasets.

Each function takes a dataset written by the ``verify`` stage and a target path; matplotlib's Agg backend, PNG.
Deflections and rates are shown in degrees (labels say so); the datasets keep radians.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.plotting import pyplot, save_figure

plt = pyplot()   # Agg backend, the project's style (pipeline.plotting)


OPEN_STYLE = {"color": "0.55", "lw": 0.8, "label": "GLA inactive"}
CLOSED_STYLE = {"color": "C0", "lw": 0.8, "label": "GLA active"}


def _save(fig, path) -> None:
    save_figure(fig, path)


def chirp_time_histories(ds, path: Path) -> None:
    """Fig. 8: WRBM, acceleration 5a and Flap 4 deflection under the chirp, open vs. closed loop."""
    t = ds.time.values
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for loop, style in (("open", OPEN_STYLE), ("closed", CLOSED_STYLE)):
        axes[0].plot(t, ds.wrbm.sel(loop=loop), **style)
        axes[1].plot(t, ds.acc_5a.sel(loop=loop), **style)
    axes[2].plot(t, np.degrees(ds.flap_deflection.sel(loop="closed", flap="flap4")), color="C3", lw=0.8)
    axes[0].set_ylabel("WRBM [N m]"), axes[1].set_ylabel("acc 5a [m/s$^2$]"), axes[2].set_ylabel("flap 4 [deg]")
    axes[2].set_xlabel("time [s]"), axes[0].legend(loc="upper left")
    axes[0].set_title("Chirp gust: nonlinear verification plant")
    fig.tight_layout()
    _save(fig, path)


def one_minus_cos(ds, path: Path) -> None:
    """Fig. 9: WRBM and Flap 4 for H = 2 m (or the nearest), and attenuation per gust gradient."""
    h = ds.gradient.values
    pick = float(h[np.argmin(np.abs(h - 2.0))])
    t = ds.time.values
    fig, axes = plt.subplots(3, 1, figsize=(8, 7))
    for loop, style in (("open", OPEN_STYLE), ("closed", CLOSED_STYLE)):
        axes[0].plot(t, ds.wrbm.sel(gradient=pick, loop=loop), **style)
    axes[1].plot(t, np.degrees(ds.flap4_deflection.sel(gradient=pick, loop="closed")), color="C3", lw=0.8)
    axes[2].bar(h, ds.wrbm_attenuation.values, width=0.3, color="C0")
    axes[2].axhline(0, color="k", lw=0.6)
    axes[0].set_ylabel("WRBM [N m]"), axes[1].set_ylabel("flap 4 [deg]"), axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"1-cos gust, H = {pick:g} m"), axes[0].legend()
    axes[2].set_xlabel("gust gradient H [m]"), axes[2].set_ylabel("p2p WRBM attenuation [dB]")
    fig.tight_layout()
    _save(fig, path)


def step_gust(ds, path: Path) -> None:
    """The sharp-edged gust's WRBM, open and closed loop."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for loop, style in (("open", OPEN_STYLE), ("closed", CLOSED_STYLE)):
        ax.plot(ds.time.values, ds.wrbm.sel(loop=loop), **style)
    ax.set_xlabel("time [s]"), ax.set_ylabel("WRBM [N m]"), ax.set_title("sharp-edged gust"), ax.legend()
    fig.tight_layout()
    _save(fig, path)


def _plot_spectrum(ax, ds, selection: dict, label: str) -> None:
    """One attenuation curve; frequencies below the dataset's ``min_coherence`` (if it has coherence) are drawn
    faintly and left out of the solid line, as they are left out of the extremes."""
    db = ds.wrbm_attenuation.sel(selection).values
    f = ds.frequency.values
    if "coherence_closed" not in ds or not ds.attrs.get("min_coherence"):
        ax.plot(f, db, lw=1.0, label=label)
        return
    coherent = ((ds.coherence_closed.sel(selection).values >= ds.attrs["min_coherence"])
                & (ds.coherence_open.sel(selection).values >= ds.attrs["min_coherence"]))
    (line,) = ax.plot(f, np.where(coherent, db, np.nan), lw=1.0, label=label)
    ax.plot(f, np.where(coherent, np.nan, db), lw=0.6, alpha=0.3, color=line.get_color())


def attenuation_spectra(ds, dim: str, path: Path, title: str, label_unit: str = "") -> None:
    """Figs. 10 and 11 (top): closed/open WRBM ratio in dB over frequency, one curve per ``dim`` value."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for value in ds[dim].values:
        _plot_spectrum(ax, ds, {dim: value}, f"{value}{label_unit}")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("frequency [Hz]"), ax.set_ylabel("WRBM closed / open [dB]"), ax.set_title(title)
    ax.legend(), ax.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def actuator_sets(ds, path: Path) -> None:
    """Fig. 11: attenuation spectra and RMS deflection per flap for each actuator set."""
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 7))
    sets = list(ds.actuator_set.values)
    for name in sets:
        _plot_spectrum(ax, ds, {"actuator_set": name}, name)
    ax.axhline(0, color="k", lw=0.6), ax.legend(), ax.grid(alpha=0.3)
    ax.set_xlabel("frequency [Hz]"), ax.set_ylabel("WRBM closed / open [dB]")
    width = 0.8 / len(sets)
    flaps = list(ds.flap.values)
    for i, name in enumerate(sets):
        bx.bar(np.arange(len(flaps)) + i * width, ds.rms_deflection.sel(actuator_set=name), width, label=name)
    bx.set_xticks(np.arange(len(flaps)) + 0.4 - width / 2, flaps)
    bx.set_ylabel("RMS deflection [deg]"), bx.legend()
    fig.tight_layout()
    _save(fig, path)


def harmonic_sweep(ds, path: Path) -> None:
    """Figs. 12/13 (simulation): steady peak-to-peak WRBM over frequency, one and two gust generators."""
    fig, axes = plt.subplots(1, len(ds.generators), figsize=(11, 4), sharey=True)
    for ax, g in zip(np.atleast_1d(axes), ds.generators.values):
        sel = ds.wrbm_p2p.sel(generators=g)
        ax.plot(ds.frequency, sel.sel(loop="open"), "o-", color="0.55", label="GLA inactive")
        ax.plot(ds.frequency, sel.sel(loop="closed"), "s-", color="C0", label="GLA active")
        ax.set_title(f"{g} gust generator{'s' if g > 1 else ''}"), ax.set_xlabel("frequency [Hz]")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("peak-to-peak WRBM [N m]"), np.atleast_1d(axes)[0].legend()
    fig.tight_layout()
    _save(fig, path)


def sequential_activation(ds, path: Path) -> None:
    """Fig. 14 (simulation): WRBM and flap deflections while the policies are switched in turn."""
    t = ds.time.values
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    ax.plot(t, ds.wrbm, lw=0.6, color="C0")
    for start, label in zip(ds.segment_start.values, ds.segment_label.values):
        ax.axvline(start, color="k", lw=0.5, ls=":")
        ax.text(start + 0.1, ax.get_ylim()[1] * 0.9, str(label), fontsize=8)
    for flap in ds.flap.values:
        bx.plot(t, np.degrees(ds.flap_deflection.sel(flap=flap)), lw=0.6, label=str(flap))
    ax.set_ylabel("WRBM [N m]"), bx.set_ylabel("deflection [deg]"), bx.set_xlabel("time [s]"), bx.legend(ncol=4)
    fig.tight_layout()
    _save(fig, path)


def rate_limit_injection(ds, path: Path) -> None:
    """Fig. 15 (simulation): WRBM, Flap 4 deflection and rate with the rate limit cut mid-run."""
    t = ds.time.values
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    axes[0].plot(t, ds.wrbm, lw=0.6)
    axes[1].plot(t, np.degrees(ds.flap_deflection), lw=0.6, color="C3")
    axes[2].plot(t, np.degrees(ds.flap_rate), lw=0.6, color="C2")
    axes[2].plot(t, ds.rate_limit, "k--", lw=0.8), axes[2].plot(t, -ds.rate_limit, "k--", lw=0.8)
    for ax in axes:
        ax.axvline(ds.attrs["injection_s"], color="k", lw=0.6, ls=":")
    axes[0].set_ylabel("WRBM [N m]"), axes[1].set_ylabel("flap 4 [deg]"), axes[2].set_ylabel("rate [deg/s]")
    axes[2].set_xlabel("time [s]")
    fig.tight_layout()
    _save(fig, path)


def stability(ds, path: Path) -> None:
    """Scenario 8: closed-loop poles (z-plane) of the implementation loop per airspeed of the envelope grid, the
    broken-loop Nyquist curve and its Bode magnitude and phase, with the unit circle / 0 dB / -180 deg lines where
    the margins are read."""
    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(16, 5))
    theta = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(theta), np.sin(theta), "k", lw=0.6)
    for u in ds.airspeed.values:
        ax.plot(ds.pole_real.sel(airspeed=u), ds.pole_imag.sel(airspeed=u), "x", ms=4, label=f"{u:g} m/s")
    ax.set_aspect("equal"), ax.set_xlabel("Re z"), ax.set_ylabel("Im z"), ax.legend()
    ax.set_title("closed-loop poles, implementation loop (policy Jacobian)")
    if "loop_gain_real" in ds:
        for u in ds.airspeed.values:
            bx.plot(ds.loop_gain_real.sel(airspeed=u), ds.loop_gain_imag.sel(airspeed=u), lw=0.8, label=f"{u:g} m/s")
        bx.plot([-1], [0], "r+", ms=12), bx.plot(np.cos(theta), np.sin(theta), "k:", lw=0.5)
        bx.set_xlabel("Re L"), bx.set_ylabel("Im L"), bx.set_title("Nyquist, loop broken at the flap command")
        bx.legend(), bx.set_xlim(-3, 3), bx.set_ylim(-3, 3)
        f = ds.frequency.values
        dx = cx.twinx()
        for u in ds.airspeed.values:
            L = ds.loop_gain_real.sel(airspeed=u).values + 1j * ds.loop_gain_imag.sel(airspeed=u).values
            line, = cx.semilogx(f, 20 * np.log10(np.maximum(np.abs(L), 1e-12)), lw=0.8, label=f"{u:g} m/s")
            # phase in (-360, 0]: the -180 deg crossings (gain-margin frequencies) read directly
            dx.semilogx(f, -np.mod(-np.degrees(np.angle(L)), 360.0), ":", lw=0.7, color=line.get_color())
        cx.axhline(0.0, color="k", lw=0.6), dx.axhline(-180.0, color="r", lw=0.5, ls="--")
        cx.set_xlim(1.0, f[-1]), cx.set_ylim(-40, 20), dx.set_ylim(-360, 0)
        cx.set_xlabel("frequency [Hz]"), cx.set_ylabel("|L| [dB] (solid)"), dx.set_ylabel("arg L [deg] (dotted)")
        cx.set_title("Bode of L: margins at 0 dB and -180 deg"), cx.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def limit_cycles(ds, path: Path) -> None:
    """Limit-cycle probes: the nominal policy's flap in calm air (sensor noise) at every envelope airspeed, and
    the flap standard deviation of every policy over airspeed."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.5))
    for u in ds.airspeed.values:
        ax.plot(ds.time, np.degrees(ds.nominal_flap_deflection.sel(airspeed=u)), lw=0.5, label=f"{u:g} m/s")
    ax.set_xlabel("time [s]"), ax.set_ylabel("flap deflection [deg]"), ax.legend(fontsize=7)
    ax.set_title("calm air with sensor noise, nominal policy")
    for name in ds.actuator_set.values:
        bx.plot(ds.airspeed, np.degrees(ds.flap_std.sel(actuator_set=name)), "o-", label=str(name))
    bx.axhline(0.3, color="r", lw=0.6, ls="--", label="0.3 deg")
    bx.set_xlabel("airspeed [m/s]"), bx.set_ylabel("flap std [deg]"), bx.set_yscale("log")
    bx.set_title("calm-air flap standard deviation"), bx.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
