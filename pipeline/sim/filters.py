"""A controller's command filter: a fixed discrete filter between a policy's output and the flap command.

Why it exists: the gain margin of the flap loops on the implementation plant is set near 39-42 Hz, where the
second bending and torsion modes answer the flap through 6 ms of dead time (docs/verification.md). A filter
that removes those frequencies from the command leaves the 8.6 Hz load path nearly untouched and gives the
policy room for gain there. It belongs to the controller -- the training plant steps it between the action and
the actuator, the exported actor carries it in every form -- so what is trained is what is deployed.

The designs are scipy's (:func:`scipy.signal.iirnotch`, :func:`scipy.signal.butter`), realised as a state space
with :func:`scipy.signal.tf2ss`; one copy of the filter acts on each command channel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FILTER_KINDS = ("none", "notch", "lowpass")


@dataclass(frozen=True)
class CommandFilter:
    """Discrete SISO filter ``x[k+1] = A x + B u``, ``y = C x + D u`` at ``dt`` [s], one copy per command.

    ``A`` (n, n), ``B`` (n,), ``C`` (n,), ``D`` a float; ``description`` says what it is (for files and logs).
    Unit gain at 0 Hz for every kind here.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    dt: float
    description: str

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    def step(self, state: np.ndarray, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample of every copy: ``(filtered command (n, n_cmd), next state (n, n_cmd, n_states))`` for the
        states ``state`` (n, n_cmd, n_states) and the commands ``command`` (n, n_cmd)."""
        return state @ self.C + self.D * command, state @ self.A.T + self.B * command[:, :, None]

    def channels(self, n_channels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of ``n_channels`` independent copies (block diagonal; states channel by channel)."""
        eye = np.eye(n_channels)
        return (np.kron(eye, self.A), np.kron(eye, self.B[:, None]), np.kron(eye, self.C[None, :]),
                self.D * eye)

    def frequency_response(self, freqs_hz: np.ndarray) -> np.ndarray:
        """``C (zI - A)^-1 B + D`` at ``z = exp(j 2 pi f dt)``, shape (n_freq,)."""
        z = np.exp(2j * np.pi * np.asarray(freqs_hz, dtype=float) * self.dt)
        eye = np.eye(self.n_states)
        return np.array([self.C @ np.linalg.solve(zk * eye - self.A, self.B) + self.D for zk in z])

    def as_dict(self) -> dict:
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(), "D": float(self.D),
                "dt": float(self.dt), "description": self.description}

    @classmethod
    def from_dict(cls, d: dict) -> "CommandFilter":
        return cls(np.array(d["A"], dtype=float).reshape(len(d["B"]), len(d["B"])), np.array(d["B"], dtype=float),
                   np.array(d["C"], dtype=float), float(d["D"]), float(d["dt"]), str(d["description"]))


def design_command_filter(kind: str, frequency_hz: float, quality: float, order: int, dt: float
                          ) -> CommandFilter | None:
    """The filter of ``kind`` at sample time ``dt`` [s]: ``"notch"`` at ``frequency_hz`` with quality factor
    ``quality`` (bandwidth ``frequency_hz / quality`` at -3 dB), ``"lowpass"`` a Butterworth of ``order`` with
    its -3 dB corner at ``frequency_hz``; ``"none"`` gives None. ``frequency_hz`` must lie below Nyquist."""
    from scipy import signal

    if kind == "none":
        return None
    if kind not in FILTER_KINDS:
        raise ValueError(f"command filter kind {kind!r}: expected one of {FILTER_KINDS}")
    if not 0.0 < frequency_hz < 0.5 / dt:
        raise ValueError(f"command filter frequency {frequency_hz} Hz: expected 0 < f < {0.5 / dt:g} Hz (Nyquist)")
    if kind == "notch":
        b, a = signal.iirnotch(frequency_hz, quality, fs=1.0 / dt)
        text = f"notch {frequency_hz:g} Hz, Q {quality:g}"
    else:
        b, a = signal.butter(order, frequency_hz, fs=1.0 / dt)
        text = f"Butterworth low-pass order {order}, {frequency_hz:g} Hz"
    A, B, C, D = signal.tf2ss(b, a)
    return CommandFilter(np.asarray(A, float), np.asarray(B, float).ravel(), np.asarray(C, float).ravel(),
                         float(np.asarray(D).ravel()[0]), float(dt), text)
