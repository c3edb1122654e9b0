"""The linear parts of the implementation loop as one discrete state-space model (issue 20).

The verification plant (:class:`~pipeline.sim.implementation.ImplementationPlant`) puts, around the linear ASE
model, an actuator chain (dead time, scaling, first-order lag, rate and position limits, backlash) and a sensor
chain (accelerometer delay, noise). The limits, the backlash and the noise are nonlinear or random; the dead
time, the scaling, the identified lag and the sensor delay are linear and, at small amplitude, *are* the loop
the real-time computer closes. :func:`implementation_loop_model` writes exactly those parts around the discrete
ASE model, sample by sample in the convention of :mod:`pipeline.sim.engine`:

- the actuator chain's output ``d[k] = p d[k-1] + (1 - p) s c[k - n]`` (lag pole ``p``, scaling ``s``, dead time
  ``n`` samples; ``c`` the controller's command) replaces the model's own actuator: the model input is the
  ``u[k]`` that puts the model's actuator state on ``d`` (``delta[k+1] = a delta[k] + b u[k] = d[k]``);
- the accelerometers are read as the controller reads them: ``C x[k] + D_w w[k] + D_u u[k-1]`` (the command
  feed-through one sample late), then ``m`` samples of sensor delay;
- the flap deflections are observed as realised, ``delta[k]``; the other outputs (loads, ...) as recorded,
  ``C x[k] + D [w[k]; u[k]]``.

The result is a :class:`DiscreteLoopModel`, which offers the interface of :class:`~pipeline.io.ase_model.
ASEModel` that the linear analysis uses (``Ad``, ``Bd``, ``C``, ``D``, ``dt``, ``inputs``, ``outputs``,
``input_index``, ``output_index``, ``airspeed``): every function of :mod:`pipeline.sim.stability` and the
baselines' evaluation analyses it unchanged. Its accelerometer outputs have no feed-through of the commands (it
is in the states), so the analysis' own "feed-through one sample late" correction is a no-op on it and the
closed loop is exact: a test holds a small-amplitude simulation of the nonlinear engine, with limits, backlash
and noise off, equal to this model's response sample by sample.

Dead time and sensor delay are exact discrete delays (shift registers), not Pade approximations: at 1 ms a
6-sample dead time is 6 poles at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.io.ase_model import ASEModel, FLAP_NAMES, NamedSignals
from pipeline.sim.actuators import ActuatorParams, delay_in_samples, lag_pole
from pipeline.sim.engine import actuator_lag_coefficients


@dataclass(eq=False)
class DiscreteLoopModel(NamedSignals):
    """A discrete linear plant with named signals: ``x[k+1] = Ad x + Bd u``, ``y = C x + D u`` (sample ``dt`` [s]).

    The analysis interface of :class:`~pipeline.io.ase_model.ASEModel` (no continuous matrices: the delays
    have none). ``attrs`` says what was put around the ASE model (:func:`implementation_loop_model`).
    """

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    output_units: tuple[str, ...]
    airspeed: float
    attrs: dict = field(default_factory=dict)

    def __post_init__(self):
        n = self.Ad.shape[0]
        if self.Ad.shape != (n, n) or self.Bd.shape != (n, len(self.inputs)) \
                or self.C.shape != (len(self.outputs), n) or self.D.shape != (len(self.outputs), len(self.inputs)):
            raise ValueError(f"inconsistent shapes: Ad {self.Ad.shape}, Bd {self.Bd.shape}, C {self.C.shape}, "
                             f"D {self.D.shape} for {len(self.inputs)} inputs and {len(self.outputs)} outputs")

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]


@dataclass(frozen=True)
class LinearChain:
    """The linear parts of the implementation chains, per flap (4,) in :data:`FLAP_NAMES` order.

    ``dead_time_samples`` (int), ``lag_pole`` (``exp(-dt/tau)``; 0 = no lag), ``scaling`` (deflection per
    command), and ``sensor_delay_samples`` (int, every accelerometer).
    """

    dead_time_samples: np.ndarray
    lag_pole: np.ndarray
    scaling: np.ndarray
    sensor_delay_samples: int

    @classmethod
    def of(cls, actuators: ActuatorParams | None, sensor_delay_s: float, dt: float) -> "LinearChain | None":
        """The linear parts of an actuator parameter set and a sensor delay [s]; None when ``actuators`` is
        None (the model's own actuators, ideal sensors: the training model's loop)."""
        n = len(FLAP_NAMES)
        if actuators is None:
            return None
        scaling = actuators.per_flap("scaling", n)
        return cls(dead_time_samples=delay_in_samples(actuators.dead_time_s, dt, n),
                   lag_pole=lag_pole(actuators.time_constant_s, dt, n),
                   scaling=np.ones(n) if scaling is None else scaling,
                   sensor_delay_samples=int(delay_in_samples(sensor_delay_s, dt, 1)[0]))


    def key(self) -> tuple:
        """A hashable identity of the chain (for caches)."""
        return (tuple(np.asarray(self.dead_time_samples).tolist()), tuple(np.asarray(self.lag_pole).tolist()),
                tuple(np.asarray(self.scaling).tolist()), int(self.sensor_delay_samples))


def implementation_loop_model(model: ASEModel, chain: LinearChain) -> DiscreteLoopModel:
    """The ASE ``model`` (discrete) with the linear implementation chain ``chain`` around it.

    Inputs: the model's (``gust_angle`` [rad] and ``flap<i>_cmd`` [rad], now the controller's commands before
    the dead time). Outputs: the model's, accelerometers as measured (delayed, feed-through one sample late),
    flap deflections as realised, the rest as recorded (module docstring). States: the model's, then per flap
    its dead-time register, then the held model input ``u[k-1]`` (4), then per accelerometer its delay register.
    """
    dt = float(model.dt)
    n_f = len(FLAP_NAMES)
    i_act, a, b = actuator_lag_coefficients(model)   # the engine's own definition of the substitution
    i_cmd = np.atleast_1d(model.input_index([f"{f}_cmd" for f in FLAP_NAMES]))
    i_w = [i for i in range(len(model.inputs)) if i not in set(i_cmd)]
    n_x, n_in = model.Ad.shape[0], len(model.inputs)
    delays = np.asarray(chain.dead_time_samples, dtype=int)
    p, s = np.asarray(chain.lag_pole, float), np.asarray(chain.scaling, float)
    acc = [i for i, name in enumerate(model.outputs) if name.startswith("acc_")]
    m = int(chain.sensor_delay_samples)
    n_dead = int(delays.sum())
    n_total = n_x + n_dead + n_f + m * len(acc)
    o_dead, o_hold, o_sens = n_x, n_x + n_dead, n_x + n_dead + n_f

    # The model input u[k] = F X[k] + H c[k]: u = ((p - a) delta[k] + (1 - p) s c_delayed[k]) / b, with
    # delta = the model's actuator state and c_delayed the dead-time register's last cell (or c itself).
    F = np.zeros((n_f, n_total))
    H = np.zeros((n_f, n_in))
    Ad = np.zeros((n_total, n_total))
    Bd = np.zeros((n_total, n_in))
    start = o_dead
    for j in range(n_f):
        F[j, i_act[j]] = (p[j] - a[j]) / b[j]
        gain = (1.0 - p[j]) * s[j] / b[j]
        n = delays[j]
        if n == 0:
            H[j, i_cmd[j]] = gain
        else:
            cells = np.arange(start, start + n)
            Bd[cells[0], i_cmd[j]] = 1.0                 # e1[k+1] = c[k]
            Ad[cells[1:], cells[:-1]] = 1.0              # e_{i+1}[k+1] = e_i[k]
            F[j, cells[-1]] += gain                      # c[k - n] = e_n[k]
            start += n
    Bu = model.Bd[:, i_cmd]
    Ad[:n_x, :n_x] = model.Ad
    Ad[:n_x] += Bu @ F
    Bd[:n_x, i_w] = model.Bd[:, i_w]
    Bd[:n_x] += Bu @ H
    Ad[o_hold:o_hold + n_f] = F                          # u[k-1] held for the sensors' feed-through
    Bd[o_hold:o_hold + n_f] = H

    C = np.zeros((len(model.outputs), n_total))
    D = np.zeros((len(model.outputs), n_in))
    Du = model.D[:, i_cmd]
    C[:, :n_x] = model.C
    D[:, i_w] = model.D[:, i_w]
    # recorded outputs: C x + D_w w + D_u u[k]
    C += Du @ F
    D += Du @ H
    # accelerometers as measured: C x + D_w w + D_u u[k-1], then m samples of delay
    for r, i in enumerate(acc):
        true_row = np.zeros(n_total)
        true_row[:n_x] = model.C[i]
        true_row[o_hold:o_hold + n_f] = Du[i]
        true_w = np.zeros(n_in)
        true_w[i_w] = model.D[i, i_w]
        if m == 0:
            C[i], D[i] = true_row, true_w
            continue
        cells = o_sens + r * m + np.arange(m)
        Ad[cells[0]] = true_row                          # l1[k+1] = measured-now value
        Bd[cells[0]] = true_w
        Ad[cells[1:], cells[:-1]] = 1.0
        C[i] = 0.0
        C[i, cells[-1]] = 1.0
        D[i] = 0.0
    attrs = {"dead_time_samples": delays.tolist(), "lag_pole": p.tolist(), "scaling": s.tolist(),
             "sensor_delay_samples": m, "base_model_states": n_x}
    return DiscreteLoopModel(Ad=Ad, Bd=Bd, C=C, D=D, dt=dt, inputs=tuple(model.inputs),
                             outputs=tuple(model.outputs), output_units=tuple(model.output_units),
                             airspeed=float(model.airspeed), attrs=attrs)
