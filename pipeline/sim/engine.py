"""Fast batched closed-loop simulation of an ASE model with a controller, nonlinear actuators and sensors.

This is the one simulator behind verification, the virtual wind tunnel, training metrics and baselines.

Plant and sampling
------------------
The discrete (ZOH, 1 ms) ASE model is linear, so its response splits into the response to the gust, which is
known in advance and is computed for the whole time series at once (:mod:`pipeline.sim.realisation`),
and the response to the flap commands, which depends on the controller and is stepped sample by sample. The
per-sample loop therefore carries only the flap-excited modes seen by the controller's sensors; the recorded
outputs are rebuilt after the loop from the (gust, flap-input) histories by the same vectorised modal filter.

At sample ``k`` (time ``k dt``) the sensors read ``y[k] = C x[k] + D_gust w[k] + D_flap u[k-1]`` -- the
plant as sampled *before* the new command reaches it (the command ``u[k-1]`` is still held) -- the controller
computes its command, and the plant advances with ``u[k]``. Recorded outputs are ``C x[k] + D [w[k]; u[k]]``,
exactly the linear model's outputs for the inputs that were applied.

Nonlinear actuators
-------------------
The model contains a linear first-order actuator per flap (state = realised deflection, ``delta[k+1] =
a delta[k] + b cmd[k]`` after ZOH). An :class:`~pipeline.sim.actuators.ActuatorBank` replaces it by choosing,
at every sample, the model's actuator input such that the model's actuator state lands exactly on the bank's
output: ``u_eff[k] = (delta_bank[k+1] - a delta_bank[k]) / b``. The aeroelastic part then sees precisely the
bank's deflection sequence (with the flap rate and acceleration terms the model derives from it), and a bank
with every nonlinearity off and the same lag reproduces the linear model to round-off.

Sensors
-------
A sensor bank (delay, noise) acts on the accelerometer channels (``acc_*``) the controllers observe; flap
deflections are observed as realised (the Hall sensors are taken as ideal, paper Table 1).

Engines
-------
The per-sample loop exists twice: compiled with numba (:mod:`pipeline.sim.compiled`, for the
exported SAC actor, the linear baselines, ``ActuatorBank``, ``SensorBank`` and :func:`rate_limit_event`) and in
numpy (:func:`_run_loop`, for any object with the interfaces). ``simulate(engine="auto")`` takes the compiled one
when it can; both compute the same thing and agree to round-off.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from threadpoolctl import threadpool_limits

from pipeline.sim.controller import Controller
from pipeline.io.ase_model import ASEModel, FLAP_NAMES
from pipeline.sim.realisation import ModalRealisation, modal_realisation
from pipeline.sim.schedule import OFF, schedule_array  # OFF re-exported: engine.OFF is public

GUST_INPUT = "gust_angle"
FLAP_COMMAND_INPUTS = tuple(f"{flap}_cmd" for flap in FLAP_NAMES)

ActuatorEvent = tuple[float, Callable[[object], None]]
"""``(time_s, action)``: ``action(actuator_bank)`` is called once, at the first sample with ``t >= time_s``."""


@dataclass
class SimulationResult:
    """Histories of one batched simulation. Shapes: ``outputs`` (n_runs, n_out, n_t); ``flap_commands``,
    ``flap_inputs`` (n_runs, 4, n_t) [rad]; ``observations`` (n_runs, n_obs, n_t) as the controllers saw them."""

    time: np.ndarray
    outputs: np.ndarray
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    flap_commands: np.ndarray
    flap_inputs: np.ndarray
    observations: np.ndarray
    observation_names: tuple[str, ...]
    info: dict = field(default_factory=dict)

    def output(self, name: str) -> np.ndarray:
        """History of one recorded output, (n_runs, n_t)."""
        return self.outputs[:, self.output_names.index(name), :]


def actuator_lag_coefficients(model: ASEModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Locate the model's flap actuator states and their ZOH lag ``delta[k+1] = a delta[k] + b cmd[k]``.

    Returns ``(state_index, a, b)``, each of shape (4,), in flap order. The actuator state of flap ``j`` is
    the state the model's ``flap_j`` output reads. Raises ``ValueError`` when the actuator states are not
    decoupled first-order lags (then a nonlinear actuator cannot be substituted this way).
    """
    iflap_out = np.atleast_1d(model.output_index(list(FLAP_NAMES)))
    icmd = np.atleast_1d(model.input_index(list(FLAP_COMMAND_INPUTS)))
    state_index = np.argmax(np.abs(model.C[iflap_out]), axis=1)
    rows = model.C[iflap_out]
    expected_rows = np.zeros_like(rows)
    expected_rows[np.arange(len(FLAP_NAMES)), state_index] = 1.0
    if not np.allclose(rows, expected_rows, atol=1e-12) or len(set(state_index)) != len(FLAP_NAMES):
        raise ValueError("model flap outputs must each read one actuator state with gain 1")
    a = model.Ad[state_index, state_index]
    b = model.Bd[state_index, icmd]
    coupled_A = model.Ad[state_index].copy()
    coupled_A[np.arange(len(FLAP_NAMES)), state_index] = 0.0
    coupled_B = model.Bd[state_index].copy()
    coupled_B[np.arange(len(FLAP_NAMES)), icmd] = 0.0
    if np.abs(coupled_A).max() > 1e-12 or np.abs(coupled_B).max() > 1e-12 or np.any(b <= 0):
        raise ValueError("model actuator states are not decoupled first-order lags driven by their own command")
    return state_index, a, b


def _as_controller_list(controller) -> list[Controller]:
    if controller is None:
        return []
    if isinstance(controller, (list, tuple)):
        return list(controller)
    return [controller]


@dataclass(frozen=True)
class RateLimitChange:
    """Event action: set the rate limit of flap number ``flap`` (0-based) to ``rate_limit_rads`` [rad/s] (0 or
    inf: unlimited). A plain value object, so the compiled loop can read what it does."""

    flap: int
    rate_limit_rads: float
    compiled_form = "rate_limit_change"  # class attribute (not a field): the compiled engine applies it itself

    def __call__(self, bank) -> None:
        limits = np.array(bank.rate_limit_rads, dtype=float, copy=True)
        limits[..., self.flap] = self.rate_limit_rads
        bank.rate_limit_rads = limits


def rate_limit_event(time_s: float, flap: str, rate_limit_rads: float) -> ActuatorEvent:
    """An actuator event that sets the rate limit [rad/s] of ``flap`` (e.g. ``"flap4"``) at ``time_s``."""
    return (float(time_s), RateLimitChange(FLAP_NAMES.index(flap), float(rate_limit_rads)))


def measured_accelerometers(controllers: Sequence[Controller]) -> tuple[str, ...]:
    """Accelerometer channels the controllers observe, in the order a sensor bank receives them."""
    names = _observation_union(controllers)
    return tuple(n for n in names if n.startswith("acc_"))


def _observation_union(controllers: Sequence[Controller]) -> tuple[str, ...]:
    names: list[str] = []
    for c in controllers:
        names += [n for n in c.observation_names if n not in names]
    return tuple(names)


ENGINES = ("auto", "compiled", "numpy")


def simulate(
    model: ASEModel,
    controller: Controller | Sequence[Controller] | None,
    gust_angle: np.ndarray,
    outputs: Sequence[str] = ("Mx",),
    actuators=None,
    sensors=None,
    schedule: np.ndarray | None = None,
    actuator_events: Sequence[ActuatorEvent] = (),
    engine: str = "auto",
    gust_memo: dict | None = None,
) -> SimulationResult:
    """Simulate ``n_runs`` closed (or open) loops of ``model`` for the gust histories ``gust_angle``.

    Parameters
    ----------
    model : the ASE model; its discrete matrices (``Ad``, ``Bd``, sample time ``model.dt``) are used.
    controller : None (open loop), one controller, or a list of controllers for sequential activation.
    gust_angle : (n_runs, n_t) or (n_t,) gust angle [rad] at each sample (held over the sample).
    outputs : model output names to record, e.g. ``("Mx", "acc_5a", "flap4")``.
    actuators : None -> the model's linear actuators; otherwise an ``ActuatorBank`` for all four flaps
        (``reset()``, ``step(cmd (n_runs, 4) rad) -> deflection (n_runs, 4)`` one sample later).
    sensors : None -> ideal accelerometers; otherwise a sensor bank with ``step(values) -> measured`` acting on
        the :func:`measured_accelerometers` channels, (n_runs, n_acc).
    schedule : which controller is active: None (controller 0 always), bool (n_t,) or (n_runs, n_t) for a
        single controller, or int controller indices with ``OFF`` (-1) for none. Inactive controllers are not
        evaluated; flaps no active controller commands get a zero command.
    actuator_events : ``(time_s, action(bank))`` pairs, e.g. :func:`rate_limit_event` (needs ``actuators``).
    engine : the per-sample loop: ``"compiled"`` (numba, :mod:`~pipeline.sim.compiled`; an error
        if a part has no compiled form), ``"numpy"`` (any controller, bank or event callable), or ``"auto"``
        (compiled when every part has a compiled form, else numpy). Both give the same result to round-off;
        ``result.info["engine"]`` says which ran. After a compiled run the banks and controllers are reset (the
        events applied to the actuator bank) instead of holding the last sample's state.
    gust_memo : a dict that keeps the gust responses (one per model, gust row and set of signals) from one call
        to the next, for callers that simulate the same gusts on the same models many times (the checkpoint
        gates); the caller owns it and keeps the models alive while it does. The result is the same.

    BLAS runs single-threaded inside (:func:`single_threaded_blas`): the products here are small, and on a
    shared 2-core machine a second BLAS thread makes them (and the eigen-decomposition) many times slower.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    with single_threaded_blas():
        return _simulate(model, controller, gust_angle, outputs, actuators, sensors, schedule, actuator_events,
                         engine, gust_memo)


_BLAS_LIMIT_DEPTH = 0


@contextmanager
def single_threaded_blas():
    """``threadpool_limits(1)`` for the block, and nothing more inside another such block: finding the BLAS
    libraries costs ~12 ms a time, and the checkpoint gates run some 15 simulations per policy in one block."""
    global _BLAS_LIMIT_DEPTH
    if _BLAS_LIMIT_DEPTH:
        yield
        return
    with threadpool_limits(1):
        _BLAS_LIMIT_DEPTH += 1
        try:
            yield
        finally:
            _BLAS_LIMIT_DEPTH -= 1


def _choose_engine(engine: str, controllers, actuators, sensors, actuator_events) -> str:
    """``"compiled"`` or ``"numpy"`` for this simulation (see :func:`simulate`)."""
    if engine == "numpy":
        return "numpy"
    if not controllers:
        return "compiled"  # open loop: only the gust response, which always has a compiled form
    from pipeline.sim import compiled

    reason = compiled.unsupported(controllers, actuators, sensors, actuator_events)
    if reason is None:
        return "compiled"
    if engine == "compiled":
        raise ValueError(f"engine='compiled' cannot run this simulation: {reason}")
    return "numpy"


def _simulate(model, controller, gust_angle, outputs, actuators, sensors, schedule, actuator_events, engine,
              gust_memo=None):
    gust = np.atleast_2d(np.asarray(gust_angle, dtype=float))
    n_runs, n_t = gust.shape
    dt = model.dt
    controllers = _as_controller_list(controller)
    sched = schedule_array(schedule, len(controllers), n_runs, n_t)
    if actuator_events and actuators is None:
        raise ValueError("actuator_events need a nonlinear actuator bank")
    engine = _choose_engine(engine, controllers, actuators, sensors, actuator_events)

    obs_names = _observation_union(controllers)
    hold = [_controller_hold(c, dt) for c in controllers]
    command_index = [np.atleast_1d(np.array([FLAP_COMMAND_INPUTS.index(n) for n in c.command_names], int))
                     for c in controllers]
    obs_index = [np.array([obs_names.index(n) for n in c.observation_names], int) for c in controllers]
    acc_index = np.array([i for i, n in enumerate(obs_names) if n.startswith("acc_")], int)

    # Gust response of everything the loop or the recording needs, for the whole series at once.
    gust_signals = tuple(dict.fromkeys(obs_names + tuple(outputs)))
    gust_part = _gust_response(model, gust_signals, gust, compiled=engine == "compiled", memo=gust_memo)
    obs_gust = gust_part[:, [gust_signals.index(n) for n in obs_names], :]

    # Recorded outputs: gust part + the response to the flap inputs that were applied, C x[k] + D u[k].
    recorded = gust_part[:, [gust_signals.index(n) for n in outputs], :]
    if controllers:
        loop = _run_compiled_loop if engine == "compiled" else _run_loop
        flap_inputs, flap_commands, observations, flap_state_part = loop(
            model, controllers, sched, hold, command_index, obs_index, acc_index, obs_names, obs_gust,
            tuple(outputs), actuators, sensors, actuator_events)
        D_flap = model.D[np.ix_(np.atleast_1d(model.output_index(list(outputs))),
                                np.atleast_1d(model.input_index(list(FLAP_COMMAND_INPUTS))))]
        recorded = recorded + flap_state_part + np.einsum("yu,rut->ryt", D_flap, flap_inputs)
    else:
        flap_inputs = np.zeros((n_runs, len(FLAP_NAMES), n_t))
        flap_commands = np.zeros((n_runs, len(FLAP_NAMES), n_t))
        observations = np.zeros((n_runs, len(obs_names), n_t))
    units = tuple(model.output_units[model.output_index(n)] for n in outputs)
    return SimulationResult(
        time=np.arange(n_t) * dt, outputs=recorded, output_names=tuple(outputs), output_units=units,
        flap_commands=flap_commands, flap_inputs=flap_inputs, observations=observations,
        observation_names=obs_names,
        info={"controllers": [getattr(c, "name", type(c).__name__) for c in controllers],
              "nonlinear_actuators": actuators is not None, "sensor_model": sensors is not None,
              "engine": engine},
    )


def _controller_hold(controller: Controller, dt: float) -> int:
    """Number of plant samples per controller sample (the controller period must be a multiple of ``dt``)."""
    ratio = float(controller.dt) / dt
    hold = int(round(ratio))
    if hold < 1 or abs(ratio - hold) > 1e-9:
        raise ValueError(f"controller dt {controller.dt} s is not a multiple of the plant dt {dt} s")
    return hold


def _gust_response(model: ASEModel, signals: Sequence[str], gust: np.ndarray, compiled: bool = False,
                   memo: dict | None = None) -> np.ndarray:
    """Open-loop response of ``signals`` to the gust histories (n_runs, n_t): (n_runs, n_sig, n_t).

    Identical gust rows (e.g. one chirp for every run) are simulated once. ``compiled``: the modal filter runs
    compiled (:func:`pipeline.sim.compiled.modal_response`) instead of one ``lfilter`` per mode. ``memo``: the
    response of each distinct row, (n_sig, n_t), kept there by (model, signals, engine, row) and read from there
    (rows are simulated independently of each other, so a row's response does not depend on its batch).
    """
    if not signals:
        return np.zeros((gust.shape[0], 0, gust.shape[1]))
    # rows compared by their bytes: np.unique(axis=0) sorts whole rows and is slow for long records
    row_id: dict[bytes, int] = {}
    inverse = np.array([row_id.setdefault(row.tobytes(), len(row_id)) for row in gust])
    unique = gust[np.unique(inverse, return_index=True)[1]]
    if memo is None:
        return _modal_gust_response(model, signals, unique, compiled)[inverse]
    keys = [(id(model), tuple(signals), compiled, row) for row in row_id]
    missing = [i for i, key in enumerate(keys) if key not in memo]
    if missing:
        for i, response in zip(missing, _modal_gust_response(model, signals, unique[missing], compiled)):
            response.flags.writeable = False
            memo[keys[i]] = (model, response)      # the model is kept: its id stays its own while memo lives
    return np.stack([memo[key][1] for key in keys])[inverse]


def _modal_gust_response(model: ASEModel, signals: Sequence[str], gust: np.ndarray, compiled: bool) -> np.ndarray:
    """Response of ``signals`` to each gust row (n_rows, n_t), from rest: (n_rows, n_sig, n_t)."""
    realisation = modal_realisation(model, (GUST_INPUT,), signals)
    if compiled and isinstance(realisation, ModalRealisation):
        from pipeline.sim.compiled import modal_response

        return modal_response(realisation, gust[:, None, :])
    return realisation.response(gust[:, None, :])


def _index_or_slice(index: np.ndarray):
    """A contiguous ascending index array as a ``slice`` (a view, no gather per sample), else the array."""
    index = np.asarray(index, dtype=int)
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


def _loop_plant(model: ASEModel, obs_names: Sequence[str], outputs: Sequence[str]):
    """Modal flap-input plant for the per-sample loop: observations with the feed-through folded in, and the
    state part of the recorded outputs.

    Returns ``(poles (n_z,), B_T (4, n_z), C_T (n_z, n_obs + n_out))``, complex, for
    ``z[k+1] = poles z[k] + u[k] B_T``; ``Re(z[k] C_T)`` is the flap-driven part of the observations followed
    by ``C x[k]`` of the outputs. The sensors read the feed-through of the command still held, ``D u[k-1]``:
    that is a mode with pole 0 driven by ``u`` (``zeta[k] = u[k-1]``) and output weight ``D``, so one product
    per sample gives all of it. (The recorded outputs' feed-through is of ``u[k]``; it is added after the loop.)
    """
    signals = tuple(dict.fromkeys(tuple(obs_names) + tuple(outputs)))
    plant = modal_realisation(model, FLAP_COMMAND_INPUTS, signals)
    obs = [signals.index(n) for n in obs_names]
    rec = [signals.index(n) for n in outputs]
    poles, B_T = plant.poles, plant.B.T
    C_T = np.hstack([plant.C.T[:, obs], plant.C.T[:, rec]])
    D_obs = plant.D[obs]
    if np.any(D_obs != 0.0):
        n_u = D_obs.shape[1]
        poles = np.concatenate([poles, np.zeros(n_u)])
        B_T = np.hstack([B_T, np.eye(n_u)])
        C_T = np.vstack([C_T, np.hstack([D_obs.T, np.zeros((n_u, len(rec)))])])
    as_complex = lambda a: np.ascontiguousarray(a, dtype=complex)  # noqa: E731
    return as_complex(poles), as_complex(B_T), as_complex(C_T)


def _sorted_events(actuator_events: Sequence[ActuatorEvent], dt: float) -> tuple[list, list[int]]:
    """Events in time order and the sample at which each acts (the first with ``t >= time_s``)."""
    events = sorted(actuator_events, key=lambda e: e[0])
    return events, [int(np.ceil(t / dt - 1e-9)) for t, _ in events]


def _active_anywhere(sched: np.ndarray, n_controllers: int) -> np.ndarray:
    """(n_controllers, n_t) bool: controller ``i`` is active in some run at sample ``k``."""
    return np.stack([np.any(sched == i, axis=0) for i in range(n_controllers)])


def _run_compiled_loop(model, controllers, sched, hold, command_index, obs_index, acc_index, obs_names, obs_gust,
                       outputs, actuators, sensors, actuator_events):
    """:func:`_run_loop` compiled (see :mod:`~pipeline.sim.compiled`); same arguments, same result."""
    from pipeline.sim import compiled

    n_runs, _, n_t = obs_gust.shape
    events, event_samples = _sorted_events(actuator_events, model.dt)
    lag = actuator_lag_coefficients(model)[1:] if actuators is not None else None
    packed_actuators = compiled.pack_actuators(actuators, lag, events, event_samples, len(FLAP_NAMES))
    packed_sensors = compiled.pack_sensors(sensors, acc_index, n_runs, n_t)
    for c in controllers:
        c.reset(n_runs)
    histories = compiled.run_loop(
        compiled.pack_plant(*_loop_plant(model, obs_names, outputs)),
        compiled.pack_controllers(controllers, hold, obs_index, command_index), packed_actuators,
        packed_sensors, sched, _active_anywhere(sched, len(controllers)), obs_gust, len(outputs))
    # leave the banks as a numpy run would have found them plus the events' changes (their states at rest)
    if actuators is not None:
        actuators.reset()
        for _, action in events:
            action(actuators)
    if sensors is not None:
        sensors.reset()
    return histories


def _run_loop(model, controllers, sched, hold, command_index, obs_index, acc_index, obs_names, obs_gust,
              outputs, actuators, sensors, actuator_events):
    """The per-sample loop: sensors -> controllers -> actuators -> flap-driven plant.

    ``obs_gust`` is the gust part of the observations, (n_runs, n_obs, n_t). Returns the histories
    ``(flap_inputs, flap_commands, observations, flap_state_part)``, (n_runs, ., n_t); the last is ``C x[k]`` of
    ``outputs`` driven by the flap inputs. Inside, the buffers are time-major (n_t, n_runs, .): the row of sample
    ``k`` is one contiguous block, so every per-sample read and write is a plain view.
    """
    obs_gust = np.ascontiguousarray(obs_gust.transpose(2, 0, 1))
    n_t, n_runs, n_obs = obs_gust.shape
    n_flaps = len(FLAP_NAMES)
    dt = model.dt
    poles, B_T, C_T = _loop_plant(model, obs_names, outputs)
    z = np.zeros((n_runs, poles.size), dtype=complex)
    y_flap = np.empty((n_runs, C_T.shape[1]), dtype=complex)
    y_obs = y_flap[:, :n_obs].real
    flap_inputs = np.zeros((n_t, n_runs, n_flaps))
    flap_commands = np.zeros((n_t, n_runs, n_flaps))
    observations = np.empty((n_t, n_runs, n_obs))
    flap_state_part = np.empty((n_t, n_runs, len(outputs)))

    if actuators is not None:
        _, a, b = actuator_lag_coefficients(model)
        inv_b = 1.0 / b
        actuators.reset()
        deflection = np.zeros((n_runs, n_flaps))
        lagged = np.empty((n_runs, n_flaps))
    if sensors is not None and hasattr(sensors, "reset"):
        sensors.reset()
    acc = _index_or_slice(acc_index) if (sensors is not None and acc_index.size) else None
    events, event_samples = _sorted_events(actuator_events, dt)
    for c in controllers:
        c.reset(n_runs)

    # Controllers active anywhere in the batch at each sample (schedules change rarely: precompute).
    active_any = _active_anywhere(sched, len(controllers))
    uniform = bool(np.all(sched == sched[:1]))
    single = len(controllers) == 1 and uniform
    if single:
        sees_all = np.array_equal(obs_index[0], np.arange(n_obs))
        observed = slice(None) if sees_all else _index_or_slice(obs_index[0])
        commanded = _index_or_slice(command_index[0])
        on, period = sched[0] != OFF, hold[0]
    command = np.zeros((n_runs, n_flaps))
    n_events = len(events)
    next_event = 0
    for k in range(n_t):
        while next_event < n_events and event_samples[next_event] <= k:
            events[next_event][1](actuators)
            next_event += 1
        measured = observations[k]
        np.matmul(z, C_T, out=y_flap)
        np.add(obs_gust[k], y_obs, out=measured)
        flap_state_part[k] = y_flap[:, n_obs:].real
        if acc is not None:
            measured[:, acc] = sensors.step(measured[:, acc])

        if single:
            # the same rule as _scheduled_command: update every `period` samples, hold between, zero when off
            if not on[k]:
                command = flap_commands[k]              # zeros
            elif k % period == 0:
                command = flap_commands[k]
                command[:, commanded] = controllers[0](measured[:, observed])
            else:
                flap_commands[k] = command
        else:
            command = _scheduled_command(k, controllers, sched, hold, command_index, obs_index, active_any,
                                         measured, command, uniform)
            flap_commands[k] = command

        if actuators is not None:
            # the model input that puts the model's actuator state on the bank's deflection
            applied = flap_inputs[k]
            new_deflection = actuators.step(flap_commands[k])
            np.multiply(deflection, a, out=lagged)
            np.subtract(new_deflection, lagged, out=applied)
            applied *= inv_b
            deflection = new_deflection
        else:
            applied = flap_commands[k]                  # the model's own actuators take the command
        z *= poles
        z += applied @ B_T
    if actuators is None:
        flap_inputs[:] = flap_commands
    return tuple(np.ascontiguousarray(h.transpose(1, 2, 0))
                 for h in (flap_inputs, flap_commands, observations, flap_state_part))


def _scheduled_command(k, controllers, sched, hold, command_index, obs_index, active_any, measured,
                       previous, uniform) -> np.ndarray:
    """Flap commands at sample ``k`` when several controllers (or per-run schedules) are in play."""
    n_runs, n_flaps = previous.shape
    command = previous.copy()
    # A controller updates its command every `hold` samples; between updates the last command is held.
    for i, c in enumerate(controllers):
        if not active_any[i][k] or k % hold[i]:
            continue
        new = c(measured[:, obs_index[i]])
        if uniform:
            command = np.zeros((n_runs, n_flaps))
            command[:, command_index[i]] = new
        else:
            rows = sched[:, k] == i
            command[rows] = 0.0
            command[np.ix_(rows, command_index[i])] = new[rows]
    off_rows = sched[:, k] == OFF
    command[off_rows] = 0.0
    return command
