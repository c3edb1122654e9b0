"""Figures of the model stage: the paper's Fig. 1 (pole-zero map and frequency responses), V-g/V-f, RFA fit,
and the wing layout (structure, panels, flaps, sensors)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.io.ase_model import ASEModel, FLAP_NAMES, ROOT_LOAD_NAMES
from pipeline.plotting import pyplot, save_figure

plt = pyplot()   # Agg backend, the project's style (pipeline.plotting)


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path)


def transmission_zeros(model: ASEModel, input_name: str, output_name: str) -> np.ndarray:
    """Finite zeros of one SISO channel of the continuous model (generalised eigenvalues of the Rosenbrock
    pencil)."""
    from scipy.linalg import eigvals

    iu, iy = model.input_index(input_name), model.output_index(output_name)
    n = model.n_states
    top = np.hstack([model.A, model.B[:, [iu]]])
    bottom = np.hstack([model.C[[iy]], model.D[[iy]][:, [iu]]])
    pencil_a = np.vstack([top, bottom])
    pencil_b = np.zeros_like(pencil_a)
    pencil_b[:n, :n] = np.eye(n)
    z = eigvals(pencil_a, pencil_b)
    return z[np.isfinite(z) & (np.abs(z) < 1e6)]


def figure_model_overview(model: ASEModel, freqs_hz: np.ndarray, path: Path) -> Path:
    """Paper Fig. 1: pole-zero map (gust -> WRBM), gust -> loads, gust -> accelerations, flap -> WRBM."""
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    ax = axes[0, 0]
    poles = np.linalg.eigvals(model.A)
    zeros = transmission_zeros(model, "gust_angle", "Mx")
    window = lambda z: z[(np.abs(z.imag) < 2 * np.pi * 45) & (z.real > -250)]  # noqa: E731
    ax.plot(window(poles).real, window(poles).imag / (2 * np.pi), "x", label="poles")
    ax.plot(window(zeros).real, window(zeros).imag / (2 * np.pi), "o", mfc="none", label="zeros gust -> WRBM")
    ax.set(xlabel="real part [1/s]", ylabel="imaginary part [Hz]", title=f"Pole-zero map, {model.airspeed:g} m/s")
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlim(-260, 40)  # the Pade delays' right-half-plane zeros lie far to the right
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    gust_loads = model.frequency_response(freqs_hz, ["gust_angle"], list(ROOT_LOAD_NAMES))[:, :, 0]
    ax = axes[0, 1]
    largest = np.abs(gust_loads).max()
    negligible = []
    for i, name in enumerate(ROOT_LOAD_NAMES):
        if np.abs(gust_loads[:, i]).max() < 1e-8 * largest:
            negligible.append(name)  # in-plane loads of a planar wing: round-off only
            continue
        unit = "N/rad" if name.startswith("F") else "N m/rad"
        ax.semilogy(freqs_hz, np.abs(gust_loads[:, i]), label=f"{name} [{unit}]")
    title = "Gust -> root loads (Mx = WRBM)"
    if negligible:
        title += f"; {', '.join(negligible)} ~ 0"
    ax.set(xlabel="frequency [Hz]", ylabel="|load / gust angle|", title=title)
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3, which="both")

    acc_names = [n for n in model.outputs if n.startswith("acc_")]
    gust_acc = model.frequency_response(freqs_hz, ["gust_angle"], acc_names)[:, :, 0]
    ax = axes[1, 0]
    for i, name in enumerate(acc_names):
        observed = name in ("acc_4a", "acc_4b", "acc_5a", "acc_5b")
        ax.semilogy(freqs_hz, np.abs(gust_acc[:, i]), lw=1.8 if observed else 0.8,
                    ls="-" if observed else "--", label=name.removeprefix("acc_") + (" (observed)" if observed else ""))
    ax.set(xlabel="frequency [Hz]", ylabel="|acceleration / gust angle| [m/s^2/rad]",
           title="Gust -> accelerometers")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3, which="both")

    flap_inputs = [f"{f}_cmd" for f in FLAP_NAMES]
    flap_wrbm = model.frequency_response(freqs_hz, flap_inputs, ["Mx"])[:, 0, :]
    ax = axes[1, 1]
    for i, name in enumerate(FLAP_NAMES):
        ax.semilogy(freqs_hz, np.abs(flap_wrbm[:, i]), label=name)
    ax.set(xlabel="frequency [Hz]", ylabel="|WRBM / flap command| [N m/rad]", title="Flap -> WRBM (authority)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return _save(fig, path)


def figure_vg_vf(airspeeds, damping, frequency_hz, flutter_speed, path: Path, n_show: int = 8) -> Path:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    for m in range(min(n_show, damping.shape[1])):
        ax1.plot(airspeeds, damping[:, m], label=f"mode {m + 1}")
        ax2.plot(airspeeds, frequency_hz[:, m])
    ax1.axhline(0, color="k", lw=0.8)
    if flutter_speed is not None:
        for ax in (ax1, ax2):
            ax.axvline(flutter_speed, color="r", ls="--", label="flutter")
    ax1.set(ylabel="damping ratio zeta [-]", title="V-g diagram")
    ax2.set(xlabel="airspeed [m/s]", ylabel="frequency [Hz]", title="V-f diagram")
    ax1.legend(fontsize=7, ncol=4)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def figure_rfa_fit(k, tabulated: dict, fitted: dict, path: Path) -> Path:
    """Tabulated (markers) vs. fitted (lines) columns in the complex plane."""
    fig, axes = plt.subplots(1, len(tabulated), figsize=(5 * len(tabulated), 4.5))
    kf = np.linspace(0, float(np.max(k)), 300)
    for ax, (name, values) in zip(np.atleast_1d(axes), tabulated.items()):
        ax.plot(values.real, values.imag, "o", label="DLM")
        curve = fitted[name](kf)
        ax.plot(curve.real, curve.imag, "-", label="RFA")
        ax.set(title=name, xlabel="real", ylabel="imaginary")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def figure_wing_layout(raw, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 7))
    corners = raw["aero_corners"] if "aero_corners" in raw.m else None
    if corners is not None:
        flap = raw["panel_flap"] if "panel_flap" in raw.m else np.full(len(corners), -1)
        for c, f in zip(corners, flap):
            poly = np.vstack([c, c[:1]])
            ax.fill(poly[:, 1], poly[:, 0], color=f"C{int(f)}" if f >= 0 else "0.9", ec="0.5", lw=0.4)
    nodes = raw["grid_g"]
    ax.plot(nodes[:, 1], nodes[:, 0], "k.-", label="beam (elastic axis)")
    if "sensor_xyz" in raw.m:
        s = raw["sensor_xyz"]
        ax.plot(s[:, 1], s[:, 0], "r^", label="accelerometers")
    ax.invert_yaxis()
    ax.set_aspect("equal")
    ax.set(xlabel="y (span) [m]", ylabel="x (downstream) [m]", title="Structure, panels, flaps (coloured), sensors")
    ax.legend(fontsize=8)
    return _save(fig, path)
