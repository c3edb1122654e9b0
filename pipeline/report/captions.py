"""Captions of the report's figures: what each figure shows and which figure of the paper it corresponds to.

:func:`caption` matches a figure's path under ``plots/`` (``<set>`` stands for an actuator set such as
``flaps34``, ``<n>`` for a number); a figure without an entry gets its file name and the notice that it has no
caption yet (the report test asks every figure of a run to have one).
"""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class Caption:
    text: str
    paper: str = ""      # e.g. "Fig. 5"; empty when the paper has no such figure

    def html_text(self) -> str:
        return self.text + (f" (paper: {self.paper})" if self.paper else " (no counterpart in the paper)")


_SET = r"(?P<set>flaps?\d+)"
_CAPTIONS: list[tuple[str, Caption]] = [
    (r"model/fig1_model_overview\.png", Caption(
        "Linear ASE model at the design airspeed: pole-zero map, gust-to-WRBM and gust-to-acceleration frequency "
        "responses (dominant flexible modes, observability of the outboard sensors) and flap-to-WRBM responses "
        "(control authority of the four flaps)", "Fig. 1")),
    (r"model/rfa_fit\.png", Caption(
        "Rational function approximation of the unsteady aerodynamics: DLM table against Roger's fit over the "
        "reduced frequency, with the relative fit error", "")),
    (r"model/vg_vf\.png", Caption(
        "Damping and frequency of the aeroelastic modes over airspeed (V-g/V-f), the search for flutter and "
        "divergence", "")),
    (r"model/wing_layout\.png", Caption(
        "The demonstrator wing: beam structure, aerodynamic panels, the four trailing-edge flaps and the ten "
        "accelerometers", "")),
    (r"identify/(?P<flap>flap\d)\.png", Caption(
        "Actuator identification of {flap}: frequency response with the fitted first-order model, static "
        "calibration, large steps (rate limit, dead time), step record against the model, cyclic test (backlash)",
        "Fig. 2")),
    (rf"train/{_SET}/training_statistics\.png", Caption(
        "SAC training of {set}: episode and moving-average reward, expected return Q0 at the start of each "
        "episode, and each episode's peak-to-peak WRBM and acceleration 5a", "Fig. 5")),
    (rf"train/{_SET}/state_trajectories\.png", Caption(
        "WRBM and acceleration 5a over the training chirp for the deterministic policy of {set} at each "
        "checkpoint, coloured by training progress", "Fig. 6")),
    (rf"train/{_SET}/wrbm_attenuation\.png", Caption(
        "Closed/open WRBM of the trained {set} policy on the linear training model over the chirp, with the "
        "harmonic-gust result at the reference frequency", "")),
    (r"verify/fig08_chirp_time_histories\.png", Caption(
        "Chirp gust on the nonlinear plant with sensor noise: WRBM, acceleration 5a and Flap 4 deflection, GLA "
        "off and on", "Fig. 8")),
    (r"verify/fig09_one_minus_cos\.png", Caption(
        "1-cos gusts of every gradient length on the nonlinear plant: WRBM with GLA off and on", "Fig. 9")),
    (r"verify/fig10_airspeed_attenuation\.png", Caption(
        "WRBM attenuation (closed/open, dB) of the Flap 4 policy under the chirp at the design and the off-design "
        "airspeeds", "Fig. 10")),
    (r"verify/fig11_actuator_sets\.png", Caption(
        "WRBM attenuation and RMS flap effort of the four actuator sets under the chirp", "Fig. 11")),
    (r"verify/fig12_13_harmonic_sweep\.png", Caption(
        "Harmonic gusts over frequency with one and two generators, simulated: peak-to-peak WRBM with GLA off "
        "and on", "Figs. 12-13 (simulation)")),
    (r"verify/fig14_sequential_activation\.png", Caption(
        "Sequential activation of the actuator sets 4 -> 34 -> 234 -> 1234 under the harmonic gust at the "
        "reference frequency (the first bending mode), simulated",
        "Fig. 14 (simulation)")),
    (r"verify/fig15_rate_limit_injection\.png", Caption(
        "Flap 4 rate limit cut to 400 deg/s during the harmonic gust at the reference frequency, simulated",
        "Fig. 15 (simulation)")),
    (r"verify/stability_poles_nyquist\.png", Caption(
        "The implementation loop (identified dead time, lag and scaling, sensor delay) linearised at every "
        "airspeed of the envelope grid: closed-loop poles, Nyquist and Bode of the broken loop (margins)", "")),
    (r"verify/limit_cycles\.png", Caption(
        "Limit-cycle probes: every policy in calm air with 1 m/s^2 accelerometer noise on the nonlinear plant at "
        "every envelope airspeed (the nominal policy's flap, and each set's flap standard deviation)", "")),
    (r"compare/fig12_sweep_1gen\.png", Caption(
        "Virtual wind tunnel, one gust generator: mean peak-to-peak WRBM over frequency with the repeat standard "
        "deviation, GLA off and on, against the simulation", "Fig. 12")),
    (r"compare/fig13_sweep_2gen\.png", Caption(
        "Virtual wind tunnel, two gust generators: mean peak-to-peak WRBM over frequency, GLA off and on, against "
        "the simulation", "Fig. 13")),
    (r"compare/fig14_sequential\.png", Caption(
        "Virtual wind tunnel: the four actuator sets activated one after the other at the reference frequency "
        "with two generators",
        "Fig. 14")),
    (r"compare/fig15_rate_limit\.png", Caption(
        "Virtual wind tunnel: Flap 4 rate limit cut to 400 deg/s at the reference frequency with one generator",
        "Fig. 15")),
    (r"baselines/wrbm_attenuation_(?P<n>[\d.]+)ms\.png", Caption(
        "Model-based baselines on the linear model at {n} m/s: open- and closed-loop |WRBM/gust| and their "
        "ratio", "")),
    (r"baselines/wrbm_reduction_(?P<f>\d+(p\d+)?)hz\.png", Caption(   # the tag of pipeline/io/metric_keys.py
        "WRBM reduction of each baseline at the reference frequency ({f} Hz), linear model and nonlinear plant",
        "")),
    (r"baselines/chirp_attenuation_nonlinear\.png", Caption(
        "Chirp attenuation of each baseline on the nonlinear plant", "")),
    (r"controllers/chirp_attenuation_(?P<n>[\d.]+)ms\.png", Caption(
        "Every controller under the chirp at {n} m/s on the nonlinear plant: closed/open WRBM (coherent "
        "frequencies only)", "Fig. 10/11 style")),
    (r"controllers/wrbm_reduction_by_scenario\.png", Caption(
        "WRBM reduction of every controller at the reference frequency: linear plant, nonlinear plant and "
        "virtual tunnel, one and two generators", "")),
    (r"controllers/one_minus_cos_wrbm\.png", Caption(
        "1-cos gust on the nonlinear plant, one panel per controller against the open loop", "Fig. 9 style")),
    (r"controllers/reduction_margin_front\.png", Caption(
        "Reduction-margin front on the implementation loop: each controller of the nominal set scaled along its "
        "gain, and every SAC checkpoint of every seed, against the deployment targets", "")),
    (r"controllers/tunnel_sweep\.png", Caption(
        "Virtual-tunnel harmonic sweeps of every controller", "Figs. 12-13 style")),
]


def caption(path: str) -> Caption | None:
    """The caption of the figure at ``path`` (relative to ``plots/``, e.g. ``train/flap4/state_trajectories.png``)."""
    for pattern, entry in _CAPTIONS:
        match = re.fullmatch(pattern, str(path))
        if match:
            fields = {k: v.replace("p", ".") if k == "f" else v for k, v in match.groupdict().items() if v}
            return Caption(entry.text.format(**fields), entry.paper)
    return None
