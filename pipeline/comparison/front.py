"""The reduction-margin front of the deployed loop (issue 20): what each design trades.

Every point is a controller on the implementation loop (identified actuators, dead time, sensor delay) at every
airspeed of the envelope grid: its WRBM reduction at the reference frequency (linear loop, design airspeed) against
its smallest phase margin over the grid (no point where some airspeed is unstable: that design has no margin).

- SAC: every checkpoint of every seed of a training (``data/policies/<set>/training_history.json``, the gate
  quantities the checkpoints were selected by);
- any linear controller (the SAC Jacobian, the static gains, the LQG) scaled by a gain factor: the factor sweeps
  the design along its own front, which shows how far it sits from the margin requirement.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.io import metric_keys as keys
from pipeline.sim import stability
from pipeline.sim.peak_to_peak import reduction_pct

GAIN_FACTORS = (0.25, 0.35, 0.5, 0.7, 0.85, 1.0, 1.2, 1.5, 2.0)
"""Gain factors of the sweep of a linear controller along its front."""


def linear_reduction_pct(loop, ss, observation_names, command_names, frequency_hz: float) -> float:
    """WRBM reduction [%] of the linear closed loop of ``loop`` with the controller ``ss`` at ``frequency_hz``."""
    f = np.array([float(frequency_hz)])
    plant = stability.plant_responses(loop, observation_names, command_names, ("Mx",), f)
    T = stability.closed_loop_gust_response(plant, stability.controller_response(ss, f, loop.dt))
    return float(reduction_pct(abs(plant.ew[0, 0, 0]), abs(T[0, 0, 0])))


def _scaled(ss, factor: float):
    A, B, C, D = ss
    return A, B, C * factor, D * factor


def gain_sweep(ss, observation_names, command_names, loops: dict, design_airspeed_ms: float, reference_hz: float,
               freqs_hz: np.ndarray, factors=GAIN_FACTORS) -> list[dict]:
    """The controller ``ss`` (A, B, C, D) scaled by each factor on the implementation ``loops`` by airspeed: one
    row per factor with ``gain_factor``, ``wrbm_reduction_pct`` (design airspeed), ``phase_margin_deg_min`` and
    ``gain_margin_db_min`` over the loops (None where a loop is unstable), ``stable`` (every airspeed)."""
    rows = []
    for factor in factors:
        scaled = _scaled(ss, float(factor))
        analyses = [stability.analyse_loop(loops[u], observation_names, command_names, scaled, freqs_hz)
                    for u in sorted(loops)]
        stable = all(a.stable for a in analyses)
        rows.append({"gain_factor": float(factor),
                     "wrbm_reduction_pct": linear_reduction_pct(loops[design_airspeed_ms], scaled, observation_names,
                                                                command_names, reference_hz),
                     "phase_margin_deg_min": min(a.phase_margin_deg for a in analyses) if stable else None,
                     "gain_margin_db_min": min((a.gain_margin_db for a in analyses), key=abs) if stable else None,
                     "stable": stable})
    return rows


def sac_checkpoints(history_file: Path, reference_hz: float) -> list[dict]:
    """Every checkpoint of every seed of a training history: ``seed``, ``checkpoint`` (1-based),
    ``wrbm_reduction_pct`` (nonlinear plant, one generator), ``phase_margin_deg_min`` (implementation loop,
    envelope; None where unstable), ``passes_gates``. Empty when the file is missing."""
    history_file = Path(history_file)
    if not history_file.exists():
        return []
    history = json.loads(history_file.read_text())
    per_seed = history.get("per_seed") or [{"seed": history.get("exported_seed"), "checkpoints":
                                            history.get("checkpoints", [])}]
    reduction = "gate_" + keys.wrbm_reduction(reference_hz, 1)
    rows = []
    for entry in per_seed:
        for i, c in enumerate(entry.get("checkpoints", [])):
            pm = c.get("gate_phase_margin_deg_min_envelope")
            rows.append({"seed": entry.get("seed"), "checkpoint": i + 1, "wrbm_reduction_pct": c.get(reduction),
                         "phase_margin_deg_min": pm if pm is not None and np.isfinite(pm) else None,
                         "passes_gates": not c.get("gates_missed")})
    return rows
