"""The training plant: the discrete ASE model reduced to the signals of the GLA task, split by input.

The model is linear, so its outputs are the sum of the response to the gust and the response to the flap
commands. The gust of a training episode is known in advance (the chirp), so its response is computed once per
plant for the whole episode; only the flap-command response is stepped, in modal coordinates: one complex
multiply per mode instead of a dense ``n_x^2`` step, and only the task's outputs are formed.

The gust states of the ASE model (penetration-delay chain) are driven by the gust alone; they make ``Ad``
defective, and the flap path does not need them, so they are removed before the flap path is diagonalised.
The diagonalisation itself is the verification simulator's
(:func:`pipeline.sim.realisation.modal_realisation`: conjugate pairs kept once, negligible modes dropped,
dense fallback), so training and verification step the same plant.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pipeline.io.ase_model import ASEModel
from pipeline.sim.engine import FLAP_COMMAND_INPUTS, actuator_lag_coefficients
from pipeline.sim.realisation import ModalRealisation, modal_realisation

GUST_INPUT = "gust_angle"
GUST_STATE_GROUP = "gust"


def without_gust_states(model: ASEModel, tolerance: float = 1e-9) -> ASEModel:
    """``model`` without its gust states, when no other state drives them (else ``model`` unchanged).

    The result is exact for the flap-command inputs: the gust states are not reachable from them.
    """
    groups = np.array(model.state_groups)
    gust = groups == GUST_STATE_GROUP
    if not gust.any():
        return model
    driven = np.abs(model.Ad[np.ix_(gust, ~gust)]).max() > tolerance * np.abs(model.Ad).max()
    commanded = np.abs(np.delete(model.Bd[gust], model.input_index(GUST_INPUT), axis=1)).max(initial=0.0) \
        > tolerance * np.abs(model.Bd).max()
    if driven or commanded:
        return model
    keep = ~gust
    return dataclasses.replace(
        model, A=model.A[np.ix_(keep, keep)], B=model.B[keep], C=model.C[:, keep],
        Ad=model.Ad[np.ix_(keep, keep)], Bd=model.Bd[keep],
        states=tuple(np.array(model.states)[keep]), state_groups=tuple(groups[keep]))


class SinglePrecisionModalStepper:
    """The flap-command path of a :class:`ModalRealisation` stepped in single precision, in place.

    Training needs throughput, not double precision (the policy itself runs in float32), so the modal state is
    ``complex64``, advanced in place (``z *= lam``, then one rank-one update per command), and the outputs come
    from one real matrix product on the state's float32 view ``[Re z_1, Im z_1, Re z_2, ...]``:
    ``Re(C z) = [Re C, -Im C] . [Re z, Im z]``. Shapes: ``z`` (n_copies, n_modes) complex64, ``command``
    (n_copies, n_cmd), outputs (n_copies, n_y) float64.
    """

    def __init__(self, realisation):
        self.poles = realisation.poles.astype(np.complex64)
        self.input_rows = [row.astype(np.complex64) for row in np.asarray(realisation.B).T]  # n_cmd x (n_modes,)
        C = np.asarray(realisation.C)
        interleaved = np.empty((2 * C.shape[1], C.shape[0]), dtype=np.float32)
        interleaved[0::2], interleaved[1::2] = C.real.T, -C.imag.T
        self.output_matrix = interleaved
        D = np.asarray(realisation.D, dtype=float)
        self.feedthrough = D.T.copy() if np.any(D) else None  # (n_cmd, n_y); the flap path usually has none

    def initial_state(self, n_copies: int) -> np.ndarray:
        return np.zeros((n_copies, len(self.poles)), dtype=np.complex64)

    def advance(self, z: np.ndarray, command: np.ndarray) -> np.ndarray:
        np.multiply(z, self.poles, out=z)
        u = np.asarray(command, dtype=np.float32)
        for j, row in enumerate(self.input_rows):
            z += u[:, j:j + 1] * row
        return z

    def observe(self, z: np.ndarray, command: np.ndarray) -> np.ndarray:
        y = (z.view(np.float32) @ self.output_matrix).astype(float)
        if self.feedthrough is not None:
            y += command @ self.feedthrough
        return y


class DoublePrecisionStepper:
    """Any realisation's own stepper (used for a dense, non-diagonalisable flap path)."""

    def __init__(self, realisation):
        self.realisation = realisation
        self._advance, self._observe = realisation.stepper()
        self._D_T = np.ascontiguousarray(np.asarray(realisation.D, dtype=float).T)

    def initial_state(self, n_copies: int) -> np.ndarray:
        return self.realisation.initial_state(n_copies)

    def advance(self, z: np.ndarray, command: np.ndarray) -> np.ndarray:
        return self._advance(z, command)

    def observe(self, z: np.ndarray, command: np.ndarray) -> np.ndarray:
        return self._observe(z) + command @ self._D_T


@dataclass(frozen=True)
class ModalPlant:
    """Batched stepping of one reduced plant for one known gust history.

    ``z`` (n_copies, n_z) is the state of the flap-command path (complex64 for a modal realisation, stepped in
    place); ``command`` (n_copies, n_cmd) [rad]; ``time_index`` (n_copies,) int; outputs (n_copies, n_y) in the
    model's units. ``gust_response`` (n_steps + 1, n_y): outputs due to the gust alone (computed in double
    precision), one extra sample of no gust at the end.
    """

    realisation: object
    gust_response: np.ndarray
    dt: float
    airspeed: float
    actuator_lag: tuple[np.ndarray, np.ndarray] | None = None
    """ZOH lag ``delta[k+1] = a delta[k] + b u[k]`` of the model's actuator of each command, ``(a, b)`` each
    (n_cmd,); None when the model's actuators are not decoupled first-order lags. An actuator chain in front of
    the plant uses it to put the model's actuator state on the chain's deflection (see
    :func:`pipeline.sim.engine.actuator_lag_coefficients`)."""
    gust_path: object = None
    """The realisation from the gust angle to the outputs (with the gust states) that ``gust_response`` came
    from; None when not kept. :meth:`response_to_gust` needs it."""

    def __post_init__(self):
        stepper = (SinglePrecisionModalStepper(self.realisation) if isinstance(self.realisation, ModalRealisation)
                   else DoublePrecisionStepper(self.realisation))
        object.__setattr__(self, "_stepper", stepper)
        object.__setattr__(self, "_impulse", None)

    @property
    def command_names(self) -> tuple[str, ...]:
        return self.realisation.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        return self.realisation.outputs

    @property
    def n_modes(self) -> int:
        return self.realisation.n_modes

    def initial_state(self, n_copies: int) -> np.ndarray:
        return self._stepper.initial_state(n_copies)

    def step(self, z: np.ndarray, command: np.ndarray) -> np.ndarray:
        """Flap-path state after one sample with ``command`` held (``z`` may be updated in place)."""
        return self._stepper.advance(z, command)

    def output(self, z: np.ndarray, command: np.ndarray, time_index: np.ndarray) -> np.ndarray:
        """Outputs at ``time_index`` for flap-path state ``z`` and the command held at that instant."""
        y = self._stepper.observe(z, command)
        y += self.gust_response[time_index]
        return y

    def flap_output(self, z: np.ndarray, command: np.ndarray) -> np.ndarray:
        """The flap-path part of the outputs (n_copies, n_y): :meth:`output` without the gust response, for a
        caller that adds the response to a gust of its own (:meth:`response_to_gust`)."""
        return self._stepper.observe(z, command)

    def response_to_gust(self, gust: np.ndarray) -> np.ndarray:
        """Outputs due to the gust history ``gust`` (n,) [rad] alone, from rest: (n + 1, n_y), one extra sample of
        no gust at the end (the layout of ``gust_response``).

        The gust path is linear and time-invariant with one input, so the response is the convolution of the
        gust with the path's impulse response (computed once by the realisation's own recursion, extended when a
        longer history asks for it; FFT convolution, equal to the recursion to round-off: ~1e-12 of the peak).
        A random episode gust costs one convolution instead of a pass of every mode over the episode.
        """
        if self.gust_path is None:
            raise ValueError("this plant keeps no gust path (build it with modal_form)")
        from scipy.signal import fftconvolve

        padded = np.append(np.asarray(gust, dtype=float), 0.0)
        n = len(padded)
        if self._impulse is None or len(self._impulse) < n:
            impulse = np.zeros((1, 1, n))
            impulse[0, 0, 0] = 1.0
            object.__setattr__(self, "_impulse", np.ascontiguousarray(self.gust_path.response(impulse)[0].T))
        if not np.any(padded):
            return np.zeros((n, self._impulse.shape[1]))
        return fftconvolve(padded[:, None], self._impulse[:n], axes=0)[:n]


def modal_form(model: ASEModel, commands: Sequence[str], outputs: Sequence[str], gust: np.ndarray) -> ModalPlant:
    """``model`` from flap ``commands`` to ``outputs`` (modal), plus its response to the gust history (n_steps,)."""
    outputs = tuple(outputs)
    flap_path = modal_realisation(without_gust_states(model), tuple(commands), outputs)
    padded = np.append(np.asarray(gust, dtype=float), 0.0)
    gust_path = modal_realisation(model, (GUST_INPUT,), outputs)
    gust_response = np.ascontiguousarray(gust_path.response(padded[None, None, :])[0].T)
    return ModalPlant(flap_path, gust_response, dt=model.dt, airspeed=model.airspeed,
                      actuator_lag=_command_lags(model, commands), gust_path=gust_path)


def _command_lags(model: ASEModel, commands: Sequence[str]) -> tuple[np.ndarray, np.ndarray] | None:
    """``(a, b)`` of the model's actuator lag for each of ``commands`` (e.g. ``"flap4_cmd"``), or None."""
    try:
        _, a, b = actuator_lag_coefficients(model)
    except ValueError:
        return None
    index = [FLAP_COMMAND_INPUTS.index(c) for c in commands]
    return a[index].copy(), b[index].copy()
