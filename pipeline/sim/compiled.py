"""Compiled (numba, nopython) per-sample loop of :func:`pipeline.sim.engine.simulate`.

The numpy loop of :mod:`~pipeline.sim.engine` spends about 1 us per numpy call, and one sample of a
nonlinear closed loop with a SAC actor takes some 30 of them. Here the same loop -- modal flap-path plant, sensor
delay and noise, controllers, actuator chain -- is one compiled function, a few microseconds per sample.

What it computes is exactly what the numpy loop computes (same sampling convention, same order of the actuator
blocks, same noise stream); only the order of floating-point summations differs, so results agree to round-off
(the SAC actor is evaluated in float32 in both, where round-off is ~1e-7 relative). Supported:

- controllers: :class:`~pipeline.sim.controllers.SACNumpyActor` (dense float32 ReLU layers, tanh, scaling) and the
  linear baselines :class:`~pipeline.sim.controllers.StaticGainController` and
  :class:`~pipeline.sim.controllers.LinearStateSpaceController` (with clipping and anti-windup);
- actuators: None (the model's linear actuators) or an :class:`~pipeline.sim.actuators.ActuatorBank` (dead
  time, scaling, lag, rate limit, position limit, backlash, each per flap) with rate-limit events made by
  :func:`~pipeline.sim.engine.rate_limit_event`;
- sensors: None or a :class:`~pipeline.sim.sensors.SensorBank` (delay, noise, quantisation). The noise is
  drawn before the loop from the bank's generator, in the blocks the bank itself would draw, so the stream and
  the generator's final state are the numpy path's.

Anything else (a hand-written controller, a duck-typed bank, an arbitrary event callable) is reported by
:func:`unsupported` and runs on the numpy loop.

Layout: runs are independent, so the kernel loops over runs outside -- in parallel threads (``prange``: each run
has its own state and scratch and writes only its own rows, so the bits do not depend on the threads; a batch of
several runs, as the controllers stage simulates, takes 44 instead of 50 s there on 2 cores) -- and time inside
(the state of one run stays in cache); histories are written run-major, ``(n_runs, n_channels, n_t)``, the layout
of the result. The one
coupling between runs in the numpy loop is kept: a controller with a state is stepped for every run of the batch
whenever it is active in any run (its command is used only where the schedule selects it).

Compilation takes a few seconds on first use and is cached on disk (``cache=True``; in
``~/.cache/gla-pipeline/numba`` unless ``NUMBA_CACHE_DIR`` is set, see :func:`_cache_outside_the_source_tree`).
"""

from __future__ import annotations

import copy
import hashlib
import os
from collections import namedtuple
from pathlib import Path
from typing import Sequence

import numba
import numba.core.caching
import numba.core.event
import numpy as np
from numba import njit, prange

from pipeline.io.stage import register_process_timer
from pipeline.sim.actuators import STEP_PARAMETERS, ActuatorBank, ActuatorParams
from pipeline.sim.sensors import SensorBank
from pipeline.sim.schedule import OFF

MLP, LINEAR = 0, 1  # controller kinds in the packed table


class ContentKeyedCacheLocator(numba.core.caching.UserProvidedCacheLocator):
    """numba's on-disk cache keyed by the module's name and the hash of its source, not by its folder.

    numba's own locators file a module's kernels under a hash of the module's *absolute folder*, so each of
    DVC's temporary copies (``dvc exp run --temp``, the queue: ``.dvc/tmp/exps/<random>/``) and each CI checkout
    compiled everything again (~10 s per stage that simulates). Here the folder under ``numba.config.CACHE_DIR``
    is ``<module file name>-<sha256 of its source, 16 hex digits>``: every copy of the same source shares it, an
    edited source gets a fresh one (numba still checks its own source stamp, also a content hash, per entry).
    """

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        with open(py_file, "rb") as source:
            digest = hashlib.sha256(source.read()).hexdigest()[:16]
        self._cache_path = os.path.join(numba.config.CACHE_DIR,
                                        f"{os.path.splitext(os.path.basename(py_file))[0]}-{digest}")


def _cache_outside_the_source_tree() -> None:
    """Keep numba's on-disk cache out of ``pipeline/verification/`` and share it between copies of the project.

    By default numba caches next to the module (``__pycache__``), inside the directory that the verify,
    baselines and controllers stages list as a DVC dependency: DVC would hash the cache files with the sources,
    and a stage would look changed whenever numba wrote one. Unless the user chose a directory
    (``NUMBA_CACHE_DIR``), the cache goes to the user's cache directory (``~/.cache/gla-pipeline/numba``); if
    that is not writable numba falls back to its default. :class:`ContentKeyedCacheLocator` goes first among
    numba's locators, so DVC's temporary copies reuse the kernels. (This sets numba's process-wide options, read
    when a cached function is defined.)
    """
    if not numba.config.CACHE_DIR:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        numba.config.CACHE_DIR = str(base / "gla-pipeline" / "numba")
    locators = numba.core.caching.CacheImpl._locator_classes
    if ContentKeyedCacheLocator not in locators:
        locators.insert(0, ContentKeyedCacheLocator)


_cache_outside_the_source_tree()


# The wall time [s] this process spends compiling numba functions (outermost ``numba:compile`` events; a function
# loaded from the on-disk cache fires none): ``compile_s`` of the stages' timings -- about zero where the cache is
# warm, tens of seconds on a new machine or after a kernel changed (issue 24).
COMPILE_TIMER = numba.core.event.TimingListener()
numba.core.event.register("numba:compile", COMPILE_TIMER)


def compile_seconds() -> float:
    """Seconds this process has spent compiling numba functions so far (see :data:`COMPILE_TIMER`)."""
    return COMPILE_TIMER.duration if COMPILE_TIMER.done else 0.0


register_process_timer("compile_s", compile_seconds)

Plant = namedtuple("Plant", "pole_re pole_im B_re B_im C_re C_im")
"""Modal flap-path plant, real and imaginary parts: poles (n_z,), ``B`` (n_flaps, n_z), ``C`` (n_sig, n_z);
``Re(z C^T)`` gives the observations' flap part followed by the recorded outputs' state part."""

Controllers = namedtuple(
    "Controllers",
    "kind hold stateful obs_start obs_index cmd_start cmd_index "
    "layer_start layer_w layer_b layer_in layer_out weights obs_scale max_deflection "
    "lin_offset lin_nx lin_x_start A B C D E limit mlp_register mlp_filter_nx")
"""Every controller of a simulation in flat arrays; controller ``i`` uses ``obs_index[obs_start[i]:obs_start[i+1]]``
(observation columns), ``cmd_index[cmd_start[i]:...]`` (flap columns), MLP layers ``layer_start[i]:...`` (offsets
into ``weights``, float32, ``W`` stored (n_in, n_out)), and for linear controllers the offsets ``lin_offset[i]``
into ``A`` ... ``E`` (float64, flattened row-major (n_x, n_x), (n_x, n_obs), (n_cmd, n_x), (n_cmd, n_obs),
(n_x, n_cmd)) and ``lin_nx[i]`` states from ``lin_x_start[i]`` in the run's controller state vector. A static gain
is a linear controller without states (its gain is ``D``). An MLP's states are its command register
(``mlp_register[i]`` entries) and its command filter's (``mlp_filter_nx[i]`` per command, the filter's SISO
``A``, ``B``, ``C``, ``D`` at the same offsets)."""

Actuators = namedtuple(
    "Actuators", ("enabled", "model_pole", "inv_model_gain", *STEP_PARAMETERS,
                  "event_sample", "event_max_step", "event_use_rate_limit"))
"""The actuator bank's step parameters (:data:`~pipeline.sim.actuators.STEP_PARAMETERS`, from the chain's table,
as :meth:`ActuatorBank.step_parameters` derives them), the model's own ZOH lag ``(a, 1/b)`` it replaces, and the
rate-limit events: from sample ``event_sample[e]`` on, the per-sample maximum change is ``event_max_step[e]``
(n_flaps,)."""

Sensors = namedtuple("Sensors", "enabled acc_index delay noise use_noise quantisation")
"""Sensor bank on the observation columns ``acc_index``: delay [samples], noise (n_t_drawn, n_runs, n_acc) already
scaled by the standard deviation (unused when ``use_noise`` is false), quantisation step (0 = none)."""


# ---- what can be compiled -----------------------------------------------------------------------------------

CONTROLLER_FORMS = ("mlp", "static_gain", "linear_state_space")


def compiled_form(part) -> str | None:
    """The compiled form a part (controller, bank, event action) declares in its own class, else None.

    Declared by the class itself (``vars(type(part))``), not inherited: a subclass that changes what a part
    does must not silently run as its parent's compiled copy.
    """
    return vars(type(part)).get("compiled_form")


def unsupported(controllers: Sequence, actuators, sensors, actuator_events: Sequence) -> str | None:
    """Why this simulation cannot run compiled (None when it can): the first unsupported part, in words."""
    for c in controllers:
        if compiled_form(c) not in CONTROLLER_FORMS:
            return f"controller of type {type(c).__name__} declares no compiled form"
    if actuators is not None and compiled_form(actuators) != "actuator_bank":
        return f"actuator bank of type {type(actuators).__name__} declares no compiled form"
    if actuators is not None and actuators.varies_by_run:
        return "an actuator bank with per-run parameters has no compiled form"
    if sensors is not None and compiled_form(sensors) != "sensor_bank":
        return f"sensor bank of type {type(sensors).__name__} declares no compiled form"
    if sensors is not None and sensors.varies_by_run:
        return "a sensor bank with per-run noise levels has no compiled form"
    for _, action in actuator_events:
        if compiled_form(action) != "rate_limit_change":
            return "actuator events other than rate_limit_event have no compiled form"
    return None


# ---- packing the Python objects into arrays -------------------------------------------------------------------

def _f64(a) -> np.ndarray:
    return np.array(a, dtype=np.float64, order="C", copy=True)


def _i64(a) -> np.ndarray:
    return np.array(a, dtype=np.int64, order="C", copy=True).reshape(-1)


def pack_plant(poles: np.ndarray, B_T: np.ndarray, C_T: np.ndarray) -> Plant:
    """The complex loop plant of ``closed_loop._loop_plant`` as real arrays for the kernel."""
    C = np.asarray(C_T).T
    return Plant(_f64(poles.real), _f64(poles.imag), _f64(B_T.real), _f64(B_T.imag), _f64(C.real), _f64(C.imag))


def pack_controllers(controllers: Sequence, hold: Sequence[int], obs_index: Sequence[np.ndarray],
                     command_index: Sequence[np.ndarray]) -> Controllers:
    """Flatten supported controllers (see :func:`unsupported`) into one :class:`Controllers` table."""
    kind, stateful, obs_scale, max_deflection, limit = [], [], [], [], []
    layer_start, layer_w, layer_b, layer_in, layer_out, weights = [0], [], [], [], [], []
    n_weights = 0
    lin_offset, lin_nx, mlp_register, mlp_filter_nx = [], [], [], []
    matrices = {name: [] for name in "ABCDE"}
    n_matrix = dict.fromkeys("ABCDE", 0)
    for c in controllers:
        n_obs, n_cmd = len(c.observation_names), len(c.command_names)
        if compiled_form(c) == "mlp":
            sizes = [W.shape for W, _ in c.layers]
            n_register = int(getattr(c, "n_register", 0))
            if sizes[0][0] != n_obs + n_register or sizes[-1][1] != n_cmd or any(
                    a[1] != b[0] for a, b in zip(sizes[:-1], sizes[1:])):
                raise ValueError(f"actor layers {sizes} do not chain from {n_obs} observations and {n_register} "
                                 f"register entries to {n_cmd} commands")
            kind.append(MLP)
            for W, b in c.layers:
                layer_w.append(n_weights)
                layer_b.append(n_weights + W.size)
                n_weights += W.size + b.size
                weights += [np.asarray(W, np.float32).ravel(), np.asarray(b, np.float32).ravel()]
                layer_in.append(W.shape[0])
                layer_out.append(W.shape[1])
            obs_scale.append(np.broadcast_to(np.asarray(c.observation_scale, float), (n_obs,)))
            max_deflection.append(c.max_deflection)
            A = B = C = D = E = np.zeros(0)
            n_filter = 0
            if getattr(c, "command_filter", None) is not None:
                f = c.command_filter
                A, B, C, D, n_filter = f.A, f.B, f.C, np.array([f.D]), f.n_states
            n_x = n_register + n_cmd * n_filter      # the register and the filter states are the actor's state
            mlp_register.append(n_register)
            mlp_filter_nx.append(n_filter)
            limit.append(np.inf)
        else:
            kind.append(LINEAR)
            mlp_register.append(0)
            mlp_filter_nx.append(0)
            obs_scale.append(np.ones(n_obs))
            max_deflection.append(0.0)
            if compiled_form(c) == "static_gain":
                A, B, C, D, E = np.zeros(0), np.zeros(0), np.zeros(0), c.gain, np.zeros(0)
                n_x = 0
            else:
                A, B, C, D, E = c.A, c.B, c.C, c.D, c.E
                n_x = c.A.shape[0]
            limit.append(c.command_limit)
        layer_start.append(len(layer_w))
        lin_nx.append(n_x)
        stateful.append(n_x > 0)
        lin_offset.append([n_matrix[name] for name in "ABCDE"])
        for name, m in zip("ABCDE", (A, B, C, D, E)):
            matrices[name].append(np.asarray(m, float).ravel())
            n_matrix[name] += np.asarray(m).size

    def flat(parts, dtype):
        return np.ascontiguousarray(np.concatenate(parts) if parts else np.zeros(0), dtype=dtype)

    def starts(counts):
        return _i64(np.concatenate([[0], np.cumsum(counts)]))

    return Controllers(
        kind=_i64(kind), hold=_i64(hold), stateful=np.array(stateful, dtype=np.bool_).reshape(-1),
        obs_start=starts([len(i) for i in obs_index]), obs_index=_i64(flat(obs_index, np.int64)),
        cmd_start=starts([len(i) for i in command_index]), cmd_index=_i64(flat(command_index, np.int64)),
        layer_start=_i64(layer_start), layer_w=_i64(layer_w), layer_b=_i64(layer_b), layer_in=_i64(layer_in),
        layer_out=_i64(layer_out), weights=flat(weights, np.float32), obs_scale=flat(obs_scale, np.float64),
        max_deflection=_f64(max_deflection).reshape(-1),
        lin_offset=np.array(lin_offset, dtype=np.int64).reshape(len(controllers), 5),
        lin_nx=_i64(lin_nx), lin_x_start=starts(lin_nx), A=flat(matrices["A"], np.float64),
        B=flat(matrices["B"], np.float64), C=flat(matrices["C"], np.float64), D=flat(matrices["D"], np.float64),
        E=flat(matrices["E"], np.float64), limit=_f64(limit).reshape(-1), mlp_register=_i64(mlp_register),
        mlp_filter_nx=_i64(mlp_filter_nx))


def _packed(value):
    """A step parameter in the kernel's types: flags bool, counts int, integer arrays int64, others float64."""
    if isinstance(value, np.ndarray):
        return _i64(value) if np.issubdtype(value.dtype, np.integer) else _f64(value)
    return value


def _no_actuators(n_flaps: int) -> Actuators:
    """The table of a simulation without a bank (``enabled`` false; the step parameters of a chain with every
    element off, never read)."""
    off = ActuatorBank(ActuatorParams(), 1.0, 1, n_flaps).step_parameters()
    z = np.zeros(n_flaps)
    return Actuators(enabled=False, model_pole=z, inv_model_gain=z.copy(),
                     **{name: _packed(value) for name, value in off.items()},
                     event_sample=np.zeros(0, np.int64), event_max_step=np.zeros((0, n_flaps)),
                     event_use_rate_limit=np.zeros(0, np.bool_))


def pack_actuators(bank: ActuatorBank | None, model_lag: tuple[np.ndarray, np.ndarray] | None,
                   actuator_events: Sequence, event_samples: Sequence[int], n_flaps: int) -> Actuators:
    """The bank's step parameters (as they are now, before the simulation resets it) and the event table.

    The events' effect on the rate limits is worked out by applying their actions, in order, to a copy of the
    bank, so the table holds exactly the maximum changes the bank would use after each event.
    """
    if bank is None:
        return _no_actuators(n_flaps)
    if bank.n_flaps != n_flaps:
        raise ValueError(f"actuator bank has {bank.n_flaps} flaps, the model {n_flaps}")
    a, b = model_lag
    p = bank.step_parameters()
    shadow = copy.copy(bank)
    table, use = [], []
    for _, action in actuator_events:
        action(shadow)
        after = shadow.step_parameters()
        table.append(after["max_step"])
        use.append(after["use_rate_limit"])
    return Actuators(
        enabled=True, model_pole=_f64(a), inv_model_gain=_f64(1.0 / b),
        **{name: _packed(value) for name, value in p.items()},
        event_sample=_i64(event_samples), event_max_step=_f64(np.reshape(table, (len(table), n_flaps))),
        event_use_rate_limit=np.array(use, dtype=np.bool_).reshape(-1))


def pack_sensors(bank: SensorBank | None, acc_index: np.ndarray, n_runs: int, n_t: int) -> Sensors:
    """The sensor bank's delay and quantisation, and its noise for ``n_t`` samples (:meth:`SensorBank.draw_noise`:
    the stream the bank itself would draw)."""
    if bank is None or acc_index.size == 0:
        return Sensors(False, _i64([]), 0, np.zeros((0, 0, 0)), False, 0.0)
    if bank.n_sensors != acc_index.size or bank.n_runs != n_runs:
        raise ValueError(f"sensor bank is for {bank.n_runs} runs of {bank.n_sensors} sensors, the simulation has "
                         f"{n_runs} runs observing {acc_index.size} accelerometers")
    noise = bank.draw_noise(n_t) if bank.uses_noise else np.zeros((0, 0, 0))
    return Sensors(True, _i64(acc_index), int(bank.delay_samples), noise, bool(bank.uses_noise),
                   float(bank.quantisation or 0.0))


def run_loop(plant: Plant, controllers: Controllers, actuators: Actuators, sensors: Sensors, sched: np.ndarray,
             active_any: np.ndarray, obs_gust: np.ndarray, n_out: int):
    """The closed loop, compiled. ``sched`` (n_runs, n_t) controller index per sample (``OFF`` = none);
    ``active_any`` (n_ctrl, n_t) whether controller ``i`` is active in any run; ``obs_gust`` (n_runs, n_obs, n_t)
    gust part of the observations. Returns ``(flap_inputs, flap_commands, observations, flap_state_part)``,
    run-major: (n_runs, n_flaps | n_obs | n_out, n_t)."""
    n_runs, n_obs, n_t = obs_gust.shape
    n_flaps = plant.B_re.shape[0]
    flap_inputs = np.zeros((n_runs, n_flaps, n_t))
    flap_commands = np.zeros((n_runs, n_flaps, n_t))
    observations = np.empty((n_runs, n_obs, n_t))
    flap_state_part = np.empty((n_runs, n_out, n_t))
    _kernel(plant, controllers, actuators, sensors, np.ascontiguousarray(sched, dtype=np.int32),
            np.ascontiguousarray(active_any, dtype=np.bool_), np.ascontiguousarray(obs_gust, dtype=np.float64),
            flap_inputs, flap_commands, observations, flap_state_part, *_scratch_sizes(controllers, n_obs, n_flaps))
    return flap_inputs, flap_commands, observations, flap_state_part


def _scratch_sizes(controllers: Controllers, n_obs: int, n_flaps: int) -> tuple[int, int, int]:
    """A run's scratch sizes: the widest layer (at least observations + flaps + 1), the controllers' total
    state count and the largest one controller has."""
    width = max([n_obs + n_flaps + 1, *controllers.layer_in, *controllers.layer_out])
    total_nx = controllers.lin_x_start[controllers.kind.shape[0]]
    max_nx = max(controllers.lin_nx, default=0)
    return int(width), int(total_nx), int(max_nx)


def modal_response(realisation, u: np.ndarray) -> np.ndarray:
    """:meth:`ModalRealisation.response <pipeline.sim.realisation.ModalRealisation.response>` compiled:
    output history (n_runs, n_y, n_t) for the input history ``u`` (n_runs, n_u, n_t), from rest.

    The same recursions, one pass over time for all modes (no per-mode temporaries); the sums over modes are
    reassociated (vectorised), so the result agrees with the numpy form to round-off, not bit for bit.
    """
    u = np.ascontiguousarray(u, dtype=np.float64)
    n_runs, _, n_t = u.shape
    y = np.empty((n_runs, realisation.C.shape[0], n_t))
    _modal_response_kernel(_f64(realisation.poles.real), _f64(realisation.poles.imag), _f64(realisation.B.real.T),
                           _f64(realisation.B.imag.T), _f64(realisation.C.real), _f64(realisation.C.imag),
                           _f64(realisation.D), u, y)
    return y


# ---- the kernels ------------------------------------------------------------------------------------------------

@njit(cache=True, fastmath={"reassoc", "nsz", "contract"})
def _modal_response_kernel(pole_re, pole_im, B_re, B_im, C_re, C_im, D, u, y):
    n_runs, n_u, n_t = u.shape
    n_y, n_m = C_re.shape
    z_re, z_im = np.empty(n_m), np.empty(n_m)
    for r in range(n_runs):
        z_re[:] = 0.0
        z_im[:] = 0.0
        for k in range(n_t):
            for o in range(n_y):
                acc = 0.0
                for m in range(n_m):
                    acc += C_re[o, m] * z_re[m] - C_im[o, m] * z_im[m]
                for q in range(n_u):
                    acc += D[o, q] * u[r, q, k]
                y[r, o, k] = acc
            for m in range(n_m):
                zr, zi = z_re[m], z_im[m]
                z_re[m] = pole_re[m] * zr - pole_im[m] * zi
                z_im[m] = pole_re[m] * zi + pole_im[m] * zr
            for q in range(n_u):
                w = u[r, q, k]
                for m in range(n_m):
                    z_re[m] += B_re[q, m] * w
                    z_im[m] += B_im[q, m] * w


@njit(cache=True, fastmath={"reassoc", "nsz", "contract"})
def _plant_outputs(p, z_re, z_im, y):
    """``y = Re(z C^T)``: reductions over the modes (fast-math reassociation lets them vectorise)."""
    n_sig, n_z = p.C_re.shape
    for o in range(n_sig):
        acc = 0.0
        for m in range(n_z):
            acc += z_re[m] * p.C_re[o, m] - z_im[m] * p.C_im[o, m]
        y[o] = acc


@njit(cache=True, inline="always")
def _plant_advance(p, z_re, z_im, u):
    """``z <- poles z + u B`` for real inputs ``u`` (n_flaps,)."""
    n_flaps, n_z = p.B_re.shape
    for m in range(n_z):
        zr, zi = z_re[m], z_im[m]
        z_re[m] = p.pole_re[m] * zr - p.pole_im[m] * zi
        z_im[m] = p.pole_re[m] * zi + p.pole_im[m] * zr
    for j in range(n_flaps):
        uj = u[j]
        if uj != 0.0:
            for m in range(n_z):
                z_re[m] += uj * p.B_re[j, m]
                z_im[m] += uj * p.B_im[j, m]


@njit(cache=True, inline="always")
def _dense(x, W, b, out, relu):
    """``out = x W + b`` (float32, accumulated over the inputs in order), then ReLU if ``relu``.

    Four inputs per pass over the outputs: each output's running sum stays in a register for four products
    (a pass per input stores and loads it again every time, and the passes over 64 or 32 outputs are short
    enough for their start-up to count) -- 1.46 -> 1.05 us for the flap4 actor. Every output's sum is the same
    sequence of float32 additions either way, so the bits do not change."""
    n_i, n_o = W.shape
    for q in range(n_o):
        out[q] = np.float32(0.0)
    p = 0
    while p + 4 <= n_i:
        x0, x1, x2, x3 = x[p], x[p + 1], x[p + 2], x[p + 3]
        for q in range(n_o):
            o = out[q]
            o += x0 * W[p, q]
            o += x1 * W[p + 1, q]
            o += x2 * W[p + 2, q]
            o += x3 * W[p + 3, q]
            out[q] = o
        p += 4
    while p < n_i:
        xp = x[p]
        for q in range(n_o):
            out[q] += xp * W[p, q]
        p += 1
    for q in range(n_o):
        v = out[q] + b[q]
        if relu and v < np.float32(0.0):
            v = np.float32(0.0)
        out[q] = v


@njit(cache=True, inline="always")
def _mlp(c, i, obs, x, x_offset, x_new, h0, h1, out):
    """SAC actor ``i``: ``max_deflection * tanh(mean(obs / scale, register))``, network in float32 like
    SACNumpyActor; its command register (``mlp_register[i]`` entries of ``x`` from ``x_offset``, none for a
    static actor) follows the observations in the input and is shifted, the new action in front, after the call;
    then each command through its copy of the command filter (states after the register; ``x_new`` scratch)."""
    o0 = c.obs_start[i]
    n_o = c.obs_start[i + 1] - o0
    for q in range(n_o):
        h0[q] = np.float32(obs[q] / c.obs_scale[o0 + q])
    n_r = c.mlp_register[i]
    for q in range(n_r):
        h0[n_o + q] = np.float32(x[x_offset + q])
    src, dst = h0, h1
    first, last = c.layer_start[i], c.layer_start[i + 1]
    for layer in range(first, last):
        w, bias = c.layer_w[layer], c.layer_b[layer]
        n_i, n_o = c.layer_in[layer], c.layer_out[layer]
        # views of this layer's weights: separate arrays let the compiler vectorise the update over outputs
        _dense(src, c.weights[w:w + n_i * n_o].reshape((n_i, n_o)), c.weights[bias:bias + n_o], dst,
               layer < last - 1)
        src, dst = dst, src
    n_cmd = c.cmd_start[i + 1] - c.cmd_start[i]
    for q in range(n_r - 1, n_cmd - 1, -1):
        x[x_offset + q] = x[x_offset + q - n_cmd]
    for q in range(n_cmd):
        action = np.float64(np.tanh(src[q]))
        if n_r:
            x[x_offset + q] = action
        out[q] = action * c.max_deflection[i]
    n_f = c.mlp_filter_nx[i]
    if n_f:
        oa, ob, oc, od = c.lin_offset[i, 0], c.lin_offset[i, 1], c.lin_offset[i, 2], c.lin_offset[i, 3]
        for q in range(n_cmd):
            s0 = x_offset + n_r + q * n_f
            u = out[q]
            y = c.D[od] * u
            for j in range(n_f):
                y += c.C[oc + j] * x[s0 + j]
            for j in range(n_f):
                acc = c.B[ob + j] * u
                for m in range(n_f):
                    acc += c.A[oa + j * n_f + m] * x[s0 + m]
                x_new[j] = acc
            for j in range(n_f):
                x[s0 + j] = x_new[j]
            out[q] = y


@njit(cache=True, inline="always")
def _row_of_sum(M, m_offset, x, x_offset, n_x, N, n_offset, y, n_y, row):
    """Row ``row`` of ``M x + N y``; ``M`` (., n_x) and ``N`` (., n_y) flattened row-major from the offsets."""
    acc = 0.0
    for s in range(n_x):
        acc += M[m_offset + row * n_x + s] * x[x_offset + s]
    for p in range(n_y):
        acc += N[n_offset + row * n_y + p] * y[p]
    return acc


@njit(cache=True, inline="always")
def _linear(c, i, obs, x, x_offset, x_new, out):
    """Linear controller ``i``: ``u = clip(C x + D y)``, ``x <- A x + B y + E (u - (C x + D y))``."""
    n_obs = c.obs_start[i + 1] - c.obs_start[i]
    n_cmd = c.cmd_start[i + 1] - c.cmd_start[i]
    n_x = c.lin_nx[i]
    oa, ob, oc, od, oe = (c.lin_offset[i, 0], c.lin_offset[i, 1], c.lin_offset[i, 2], c.lin_offset[i, 3],
                          c.lin_offset[i, 4])
    lim = c.limit[i]
    for q in range(n_cmd):
        out[q] = _row_of_sum(c.C, oc, x, x_offset, n_x, c.D, od, obs, n_obs, q)
    for s in range(n_x):
        x_new[s] = _row_of_sum(c.A, oa, x, x_offset, n_x, c.B, ob, obs, n_obs, s)
    for q in range(n_cmd):
        clipped = min(max(out[q], -lim), lim)
        error = clipped - out[q]
        out[q] = clipped
        if error != 0.0:
            for s in range(n_x):
                x_new[s] += c.E[oe + s * n_cmd + q] * error
    for s in range(n_x):
        x[x_offset + s] = x_new[s]


def actuator_record(bank: ActuatorBank, commands: np.ndarray) -> np.ndarray:
    """A whole command record ``(n_t, n_flaps)`` [rad] through the bank's chain, from rest: deflections, same
    shape. The compiled step of the closed loop (:func:`_actuator_step`), looped over the record."""
    n_flaps = bank.n_flaps
    packed = pack_actuators(bank, (np.zeros(n_flaps), np.ones(n_flaps)), (), (), n_flaps)
    return _actuator_record(packed, np.ascontiguousarray(commands, dtype=np.float64))


@njit(cache=True)
def _actuator_record(a, commands):
    n_t, n_flaps = commands.shape
    buffer = np.zeros((a.buffer_length, n_flaps))
    lag_state, servo, flap = np.zeros(n_flaps), np.zeros(n_flaps), np.zeros(n_flaps)
    out = np.empty((n_t, n_flaps))
    for k in range(n_t):
        _actuator_step(a, commands[k], k, buffer, lag_state, servo, flap, a.max_step, a.use_rate_limit, out[k])
    return out


@njit(cache=True, inline="always")
def _actuator_step(a, cmd, k, buffer, lag_state, servo, flap, max_step, use_rate_limit, out):
    """One sample of the actuator chain for one run (the order and arithmetic of ActuatorBank.step)."""
    n_flaps = cmd.shape[0]
    length = a.buffer_length
    write = k % length
    for j in range(n_flaps):
        x = cmd[j]
        if a.use_delay:
            buffer[write, j] = x
            x = buffer[(write - a.delays[j]) % length, j]
        if a.use_lag:
            lag_state[j] = lag_state[j] * a.pole[j] + a.lag_gain[j] * x
            x = lag_state[j]
        elif a.use_scaling:
            x = x * a.scaling[j]
        if use_rate_limit:
            change = x - servo[j]
            if change > max_step[j]:
                change = max_step[j]
            if change < -max_step[j]:
                change = -max_step[j]
            servo[j] += change
            if a.use_position_limit:
                servo[j] = max(min(servo[j], a.position_limit[j]), -a.position_limit[j])
            x = servo[j]
        elif a.use_position_limit:
            x = max(min(x, a.position_limit[j]), -a.position_limit[j])
        if a.use_backlash:
            flap[j] = min(max(flap[j], x - a.half_backlash[j]), x + a.half_backlash[j])
            x = flap[j]
        out[j] = x


@njit(cache=True, inline="always")
def _copy(source, target):
    """``target[:] = source`` for 1-d arrays of one length, as a loop: numba's slice assignment also compiles
    its shape-mismatch error (string formatting), ~10 s of the kernel's first compilation (70 -> 60 s, issue 24)."""
    for j in range(target.shape[0]):
        target[j] = source[j]


@njit(cache=True, parallel=True)
def _kernel(plant, ctrl, act, sens, schedule, active_any, obs_gust, flap_inputs, flap_commands, observations,
            state_part, width, total_nx, max_nx):
    """Every run of the batch, in parallel threads (``prange``; as many as ``numba.set_num_threads`` allows,
    by default the machine's cores; a gate worker takes one): a run reads only the shared tables and its own rows
    of the inputs and writes only its own rows of the histories, and its arithmetic does not depend on which
    thread runs it, so the bits do not either. ``width``, ``total_nx``, ``max_nx``: :func:`_scratch_sizes`
    (computed before the call: with the loops that size them inside, the kernel's first compilation took ~62
    instead of ~47 s, three measurements, issue 24)."""
    for run in prange(obs_gust.shape[0]):
        _run(run, plant, ctrl, act, sens, schedule, active_any, obs_gust, flap_inputs, flap_commands, observations,
             state_part, width, total_nx, max_nx)


@njit(cache=True)
def _run(r, p, c, a, s, sched, active_any, obs_gust, flap_inputs, flap_commands, observations, state_part,
         width, total_nx, max_nx):
    """Run ``r`` of :func:`_kernel`, with its own state and scratch."""
    n_runs, n_obs, n_t = obs_gust.shape
    n_flaps, n_z = p.B_re.shape
    n_sig = p.C_re.shape[0]
    n_ctrl = c.kind.shape[0]
    n_events = a.event_sample.shape[0]
    n_acc = s.acc_index.shape[0]

    z_re, z_im = np.zeros(n_z), np.zeros(n_z)
    y = np.empty(n_sig)
    measured = np.empty(n_obs)
    obs_i = np.empty(n_obs)
    new = np.empty(n_flaps)
    cmd = np.zeros(n_flaps)
    applied = np.zeros(n_flaps)
    deflection, realised = np.zeros(n_flaps), np.zeros(n_flaps)
    h0, h1 = np.zeros(width, np.float32), np.zeros(width, np.float32)
    x_ctrl, x_new = np.zeros(total_nx), np.zeros(max_nx)
    act_buffer = np.zeros((a.buffer_length, n_flaps))
    lag_state, servo, flap = np.zeros(n_flaps), np.zeros(n_flaps), np.zeros(n_flaps)
    max_step = np.empty(n_flaps)
    sens_buffer = np.zeros((s.delay + 1, n_acc))

    _copy(a.max_step, max_step)
    use_rate_limit = a.use_rate_limit
    next_event = 0
    for k in range(n_t):
        while next_event < n_events and a.event_sample[next_event] <= k:
            _copy(a.event_max_step[next_event], max_step)
            use_rate_limit = a.event_use_rate_limit[next_event]
            next_event += 1

        # sensors read the plant before the new command: gust part + flap part (feed-through of u[k-1])
        _plant_outputs(p, z_re, z_im, y)
        for o in range(n_obs):
            measured[o] = obs_gust[r, o, k] + y[o]
        for o in range(n_sig - n_obs):
            state_part[r, o, k] = y[n_obs + o]
        if s.enabled:
            write = k % (s.delay + 1)
            for q in range(n_acc):
                sens_buffer[write, q] = measured[s.acc_index[q]]
            read = (k + 1) % (s.delay + 1)  # the oldest entry: written `delay` samples ago
            for q in range(n_acc):
                value = sens_buffer[read, q]
                if s.use_noise:
                    value += s.noise[k, r, q]
                if s.quantisation > 0.0:
                    value = np.rint(value / s.quantisation) * s.quantisation
                measured[s.acc_index[q]] = value
        for o in range(n_obs):
            observations[r, o, k] = measured[o]

        # controllers: each updates every `hold` samples; its command is used where the schedule selects it
        active = sched[r, k]
        for i in range(n_ctrl):
            if k % c.hold[i] != 0 or not (active == i or (c.stateful[i] and active_any[i, k])):
                continue
            o0 = c.obs_start[i]
            for q in range(c.obs_start[i + 1] - o0):
                obs_i[q] = measured[c.obs_index[o0 + q]]
            if c.kind[i] == MLP:
                _mlp(c, i, obs_i, x_ctrl, c.lin_x_start[i], x_new, h0, h1, new)
            else:
                _linear(c, i, obs_i, x_ctrl, c.lin_x_start[i], x_new, new)
            if active == i:
                cmd[:] = 0.0
                c0 = c.cmd_start[i]
                for q in range(c.cmd_start[i + 1] - c0):
                    cmd[c.cmd_index[c0 + q]] = new[q]
        if active == OFF:
            cmd[:] = 0.0
        for j in range(n_flaps):
            flap_commands[r, j, k] = cmd[j]

        if a.enabled:
            # the model input that puts the model's actuator state on the bank's deflection
            _actuator_step(a, cmd, k, act_buffer, lag_state, servo, flap, max_step, use_rate_limit, realised)
            for j in range(n_flaps):
                applied[j] = (realised[j] - deflection[j] * a.model_pole[j]) * a.inv_model_gain[j]
                deflection[j] = realised[j]
        else:
            _copy(cmd, applied)
        for j in range(n_flaps):
            flap_inputs[r, j, k] = applied[j]
        _plant_advance(p, z_re, z_im, applied)
