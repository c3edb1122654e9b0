"""Accelerometer signal conditioning: the analogue anti-aliasing low-pass in front of the 1 kHz sampler.

A sampled-data accelerometer chain always low-passes the analogue signal before the A/D converter. In the ASE
model this matters twice: (1) the structural model reaches 605 Hz, above the 500 Hz Nyquist frequency of the
1 ms controller, so unfiltered accelerations alias those modes into the control band; (2) accelerations see
the flap inertia directly (a commanded flap motion reaches the accelerometers without structural filtering),
so a controller that feeds accelerations back to inboard flaps has loop gain at the 270-340 Hz modes, where the
demonstrator's trained multi-flap policies went unstable (docs/model.md, docs/training.md).

The filter is part of the continuous plant, i.e. it acts before the zero-order-hold sampling, as the analogue
filter does: :func:`append_output_filters` appends its states to the continuous model, whose ZOH
discretisation then samples the filtered signal. Every ``acc_*`` output of the model is the filtered one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

SENSOR_FILTER_GROUP = "sensor_filter"


@dataclass(frozen=True)
class SensorFilter:
    """Butterworth low-pass of ``order`` with its -3 dB frequency at ``cutoff_hz`` [Hz], unit DC gain."""

    order: int
    cutoff_hz: float

    def __post_init__(self):
        if not isinstance(self.order, int) or self.order < 1:
            raise ValueError(f"sensor filter order must be an integer >= 1, got {self.order!r}")
        if not self.cutoff_hz > 0:
            raise ValueError(f"sensor filter cutoff must be > 0 Hz, got {self.cutoff_hz!r}")

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Continuous ``(A (n, n), B (n, 1), C (1, n))`` of one channel (strictly proper: no feed-through)."""
        num, den = signal.butter(self.order, 2 * np.pi * self.cutoff_hz, analog=True)
        A, B, C, D = signal.tf2ss(num, den)
        if np.abs(D).max() > 0:
            raise AssertionError("an analogue Butterworth low-pass is strictly proper")
        return A, B, C

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """Complex gain at ``f_hz`` (analytic, for tests and figures)."""
        num, den = signal.butter(self.order, 2 * np.pi * self.cutoff_hz, analog=True)
        return signal.freqs(num, den, worN=2 * np.pi * np.asarray(f_hz, dtype=float))[1]


def append_output_filters(parts: dict, output_names: list[str], sensor_filter: SensorFilter) -> dict:
    """Continuous model ``parts`` (``A, B, C, D, states, state_groups, outputs``) with the named outputs
    replaced by their low-passed versions: per output ``y = C x + D u`` a filter ``xf' = Af xf + Bf y``,
    ``y_filtered = Cf xf`` whose states are appended (group ``sensor_filter``). Other outputs are unchanged."""
    A, B, C, D = parts["A"], parts["B"], parts["C"], parts["D"]
    Af, Bf, Cf = sensor_filter.state_space()
    nx, nf = A.shape[0], Af.shape[0]
    rows = [parts["outputs"].index(name) for name in output_names]
    n_new = nf * len(rows)
    A_new = np.zeros((nx + n_new, nx + n_new))
    A_new[:nx, :nx] = A
    B_new = np.vstack([B, np.zeros((n_new, B.shape[1]))])
    C_new = np.hstack([C, np.zeros((C.shape[0], n_new))])
    D_new = D.copy()
    states, groups = list(parts["states"]), list(parts["state_groups"])
    for j, row in enumerate(rows):
        idx = nx + j * nf + np.arange(nf)
        A_new[np.ix_(idx, idx)] = Af
        A_new[idx, :nx] = Bf @ C[row][None, :]
        B_new[idx] = Bf @ D[row][None, :]
        C_new[row] = 0.0
        C_new[row, idx] = Cf[0]
        D_new[row] = 0.0
        states += [f"filter{i + 1}_{parts['outputs'][row]}" for i in range(nf)]
        groups += [SENSOR_FILTER_GROUP] * nf
    return {**parts, "A": A_new, "B": B_new, "C": C_new, "D": D_new, "states": tuple(states),
            "state_groups": tuple(groups)}
