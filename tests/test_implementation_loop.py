"""The linear implementation loop (issue 20): the one linearisation of the plant the tunnel will have.

- With limits, backlash and noise off, the nonlinear engine at small amplitude and the linear loop model give the
  same response sample by sample (static gain and a dynamic controller, toy model).
- Its poles say what the engine does: a loop it calls unstable grows in the engine at the pole's frequency,
  one it calls stable decays.
- Disk margins against the textbook values; margins only for stable loops.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from pipeline.model.toy import toy_ase_model
from pipeline.sim import stability
from pipeline.sim.actuators import ActuatorParams
from pipeline.sim.controllers import LinearStateSpaceController, StaticGainController
from pipeline.sim.implementation import ImplementationPlant
from pipeline.sim.implementation_loop import LinearChain, implementation_loop_model
from pipeline.sim.response import oscillation_statistics

OBS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")
CMD = ("flap4_cmd",)
GAIN = np.array([[-2e-3, -2e-3, -6e-3, -6e-3, 0.2]])

# identified-like linear parts: dead time 6 samples, 10.4 ms lag, scaling 0.993, 3 samples of sensor delay
LINEAR_ACTUATORS = ActuatorParams(time_constant_s=np.full(4, 0.0104), dead_time_s=np.full(4, 0.006),
                                  scaling=np.array([0.98, 1.02, 0.99, 0.993]))


def linear_plant(sensor_delay_s=0.003, actuators=LINEAR_ACTUATORS) -> ImplementationPlant:
    return ImplementationPlant(actuators=actuators, sensor_delay_s=sensor_delay_s, sensor_noise_ms2=0.0)


def simulate_loop_model(loop, controller_ss, gust, outputs):
    """The closed loop of ``loop`` (a DiscreteLoopModel) with a controller (A, B, C, D), stepped directly."""
    Ac, Bc, Cc, Dc = controller_ss
    iy, iu = loop.output_index(list(OBS)), loop.input_index(list(CMD))
    iw, io = loop.input_index("gust_angle"), loop.output_index(list(outputs))
    x, xc = np.zeros(loop.n_states), np.zeros(Ac.shape[0])
    out = np.empty((len(outputs), gust.size))
    for k, w in enumerate(gust):
        u = np.zeros(len(loop.inputs))
        u[iw] = w
        y = loop.C[iy] @ x + loop.D[iy] @ u          # no command feed-through into the observations
        c = Cc @ xc + Dc @ y
        xc = Ac @ xc + Bc @ y
        u[iu] = c
        out[:, k] = loop.C[io] @ x + loop.D[io] @ u
        x = loop.Ad @ x + loop.Bd @ u
    return out


@pytest.mark.parametrize("sensor_delay_s", [0.0, 0.003])
@pytest.mark.parametrize("dynamic", [False, True])
def test_small_amplitude_engine_equals_the_linear_loop_sample_by_sample(sensor_delay_s, dynamic):
    model = toy_ase_model(airspeed=30.0)
    plant = linear_plant(sensor_delay_s)
    if dynamic:  # the gain behind a first-order low-pass at 30 Hz: a controller with a state
        b, a = signal.butter(1, 30.0, fs=1.0 / model.dt)
        A, B, C, D = signal.tf2ss(b, a)
        ss = (A, B @ GAIN, C, D @ GAIN)
        controller = LinearStateSpaceController(*ss, OBS, CMD, model.dt, command_limit=1.0)
    else:
        ss = stability.static_gain_state_space(GAIN)
        controller = StaticGainController(GAIN, OBS, CMD, model.dt, command_limit=1.0)
    t = np.arange(3000) * model.dt
    gust = 1e-3 * np.sin(2 * np.pi * 8.6 * t) * (t < 1.5)
    outputs = ("Mx", "flap4", "acc_5a")
    r = plant.simulate(model, controller, gust[None], outputs=outputs)
    linear = simulate_loop_model(plant.loop_model(model), ss, gust, ("Mx", "flap4"))
    for i, name in enumerate(("Mx", "flap4")):
        engine = r.output(name)[0]
        assert np.abs(engine - linear[i]).max() <= 1e-6 * np.abs(engine).max(), name
    assert np.abs(r.output("flap4")).max() > 1e-5      # the flap moved: the comparison is not of zeros


def test_loop_model_is_the_model_for_the_linear_plant_and_carries_every_delay():
    model = toy_ase_model()
    assert ImplementationPlant(actuators=None, nonlinear=False).loop_model(model) is model
    plant = linear_plant(0.003)
    loop = plant.loop_model(model)
    assert plant.loop_model(model) is loop                                   # kept per model
    # states: the model's, 6 dead-time cells per flap, 4 held inputs, 3 delay cells per accelerometer
    n_acc = sum(name.startswith("acc_") for name in model.outputs)
    assert loop.n_states == model.n_states + 4 * 6 + 4 + 3 * n_acc
    assert loop.attrs["dead_time_samples"] == [6, 6, 6, 6] and loop.attrs["sensor_delay_samples"] == 3
    # the observations carry no command feed-through (it is in the states)
    iy, iu = loop.output_index(list(OBS)), loop.input_index(list(CMD))
    assert np.all(loop.D[np.ix_(iy, iu)] == 0.0)


def test_dead_time_costs_exactly_its_phase():
    """One extra sample of dead time multiplies the broken loop by z^-1: |L| unchanged, arg L lags 360 f dt."""
    model = toy_ase_model()
    freqs = np.array([2.0, 8.6, 40.0])
    a = LinearChain.of(LINEAR_ACTUATORS, 0.003, model.dt)
    b = LinearChain.of(LINEAR_ACTUATORS.with_values(dead_time_s=np.full(4, 0.007)), 0.003, model.dt)
    La = stability.loop_transfer(implementation_loop_model(model, a), GAIN, OBS, CMD[0], freqs)
    Lb = stability.loop_transfer(implementation_loop_model(model, b), GAIN, OBS, CMD[0], freqs)
    np.testing.assert_allclose(Lb, La * np.exp(-2j * np.pi * freqs * model.dt), rtol=1e-9)


def _oscillating_gain(model, plant):
    """A gain on the toy's accelerometers scaled to just past the implementation loop's stability boundary."""
    base = np.array([[-2e-3, -2e-3, -6e-3, -6e-3, 0.0]])
    loop = plant.loop_model(model)
    radius = lambda g: stability.spectral_radius(  # noqa: E731
        stability.closed_loop_matrix(loop, OBS, CMD, g * base))
    lo, hi = 1.0, 2.0
    while radius(hi) < 1.0:
        hi *= 2.0
    for _ in range(40):                      # bisection on the boundary
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) < 1.0 else (lo, mid)
    return lo * base, hi * 1.05 * base


def test_the_least_stable_pole_predicts_the_engines_limit_cycle():
    """Past the boundary the nonlinear loop (noise, rate and position limits on) oscillates at the frequency of
    the linear loop's least stable pole (within 1 Hz); just inside it, calm air stays quiet. (Backlash off here:
    on the toy a backlash-sized cycle shifts the frequency by its describing function; the committed policy's
    case, with backlash, is in test_committed_policy_limit_cycle.)"""
    model = toy_ase_model(airspeed=40.0)
    table1 = ActuatorParams(time_constant_s=0.0104, dead_time_s=0.006, position_limit_rad=np.radians(16.0),
                            rate_limit_rads=np.radians(700.0), scaling=0.993)
    noisy = ImplementationPlant(actuators=table1, sensor_delay_s=0.003, sensor_noise_ms2=1.0, seed=7)
    stable_gain, unstable_gain = _oscillating_gain(model, noisy)
    loop = noisy.loop_model(model)
    freqs = np.geomspace(0.05, 500.0, 4000)
    unstable = stability.analyse_loop(loop, OBS, CMD, unstable_gain, freqs)
    assert not unstable.stable and unstable.gain_margin_db is None and unstable.disk is None
    calm = np.zeros((1, 20001))
    records = {}
    for label, gain in (("stable", stable_gain * 0.8), ("unstable", unstable_gain)):
        ctrl = StaticGainController(gain, OBS, CMD, model.dt, command_limit=np.radians(10.0))
        r = noisy.simulate(model, ctrl, calm, outputs=("flap4",))
        records[label] = r.output("flap4")[0, 10000:]
    quiet = oscillation_statistics(records["stable"], model.dt, 17.2)
    cycling = oscillation_statistics(records["unstable"], model.dt, 1.0)
    assert np.degrees(cycling.std) > 10 * np.degrees(quiet.std)
    # the saturating command limit shifts the cycle by its describing function: within 5 % on the toy (the
    # committed policy on the demonstrator, a softer cycle, is held to 1 Hz)
    assert abs(cycling.dominant_frequency_hz - unstable.largest_pole_frequency_hz) < 0.05 * unstable.largest_pole_frequency_hz


def test_disk_margin_of_a_first_order_loop_matches_the_closed_form():
    """``L = k / (s + 1)`` with k = 2: S = (s + 1) / (s + 3); max |S - 1/2| = 1/2 (1 at infinity ...) -- on a
    frequency grid, alpha = 1 / max|S - 1/2|; the disk phase margin is 2 atan(alpha / 2)."""
    w = np.geomspace(1e-3, 1e4, 200001)
    s = 1j * w
    L = 2.0 / (s + 1.0)
    S = (1.0 / (1.0 + L))[:, None, None]
    disk = stability.disk_margin(w / (2 * np.pi), S)
    expected_alpha = 1.0 / np.abs(1.0 / (1.0 + L) - 0.5).max()
    assert disk.alpha == pytest.approx(expected_alpha, rel=1e-9)
    # at w = 0: S = 1/3, |S - 1/2| = 1/6; at w -> inf: S -> 1, |S - 1/2| -> 1/2: alpha -> 2 (infinite GM)
    assert disk.alpha == pytest.approx(2.0, rel=1e-3)
    assert disk.phase_margin_deg == pytest.approx(np.degrees(2 * np.arctan(disk.alpha / 2)), rel=1e-12)
    assert disk.sensitivity_peak_db == pytest.approx(0.0, abs=1e-3)     # |S| <= 1 for this loop


@pytest.mark.parametrize("shape", ["resonant 4x4", "flat 4x4 (the bounds keep everything)", "1x1", "tied peaks",
                                   "2x3"])
def test_the_singular_value_peak_is_the_whole_stacks_svd_bit_for_bit(shape):
    """largest_singular_value_peak takes the SVD only where its bounds leave a candidate: its index and value are
    np.linalg.svd's argmax (first of equal maxima) and max over the whole stack, bit for bit."""
    rng = np.random.default_rng(7)
    n = 5000
    f = np.linspace(0.0, 1.0, n)
    M = rng.normal(size=(n, 4, 4)) + 1j * rng.normal(size=(n, 4, 4))
    if shape.startswith("resonant"):
        M *= (1.0 / (0.01 + np.abs(f - 0.4)))[:, None, None]
    elif shape.startswith("flat"):
        M = 0.5 * np.eye(4)[None] + 1e-3 * M
    elif shape == "1x1":
        M = M[:, :1, :1] / (0.02 + np.abs(f - 0.7))[:, None, None]
    elif shape == "tied peaks":
        M[3000], M[1200] = M[4000], M[4000]      # the same largest matrix three times: the first index wins
        M[[1200, 3000, 4000]] *= 50.0
    else:
        M = M[:, :2, :3]
    i, peak = stability.largest_singular_value_peak(M)
    sigma = np.linalg.svd(M, compute_uv=False)[:, 0]
    assert i == int(np.argmax(sigma))
    assert np.float64(peak).tobytes() == np.float64(sigma.max()).tobytes()
    if shape == "tied peaks":
        assert i == 1200


def _with_singular_values(rng, squared: np.ndarray, count: int) -> np.ndarray:
    """``count`` complex q x q matrices ``U diag(sqrt(squared)) V^H`` with random unitary ``U``, ``V``."""
    q = len(squared)
    out = np.empty((count, q, q), complex)
    for f in range(count):
        U, _ = np.linalg.qr(rng.normal(size=(q, q)) + 1j * rng.normal(size=(q, q)))
        V, _ = np.linalg.qr(rng.normal(size=(q, q)) + 1j * rng.normal(size=(q, q)))
        out[f] = U @ np.diag(np.sqrt(squared)) @ V.conj().T
    return out


@pytest.mark.parametrize("squared", [(0.89, 0.92, 0.93, 1.13), (0.2, 1.0, 1.0, 1.05), (0.0, 0.0, 0.0, 1.0),
                                     (1.0, 1.0, 1.0, 1.0), (0.3, 0.9), (0.7,)],
                         ids=["clustered", "small outlier", "rank one", "all equal", "2x2", "1x1"])
def test_the_refined_bounds_hold_and_close_in_where_the_first_ones_do_not(squared):
    """The second pass of largest_singular_value_peak: upper >= sigma_max^2 >= lower for every matrix, and both
    within 1e-6 of it where the eigenvalues of M^H M cluster -- the first pass's lower bound lies more than 5 %
    below there (9 % in the four-flap loop's sensitivity with these eigenvalues, whose first pass left ~3 000
    of 20 000 frequencies)."""
    rng = np.random.default_rng(11)
    M = _with_singular_values(rng, np.array(squared), 200)
    exact = max(squared)
    upper, lower = stability._refined_sigma_squared_bounds(M)
    assert np.all(upper >= exact * (1 - 1e-12)) and np.all(lower <= exact * (1 + 1e-12))
    if squared[0] == 0.89:
        assert np.all(upper - exact < 1e-6 * exact) and np.all(exact - lower < 1e-6 * exact)
        first_upper, first_lower = stability._sigma_squared_bounds(M)
        assert np.all(first_upper >= exact * (1 - 1e-12)) and np.median(exact - first_lower) > 0.05 * exact


def test_mimo_disk_margin_is_never_larger_than_the_single_loop_margins():
    model = toy_ase_model()
    plant = linear_plant()
    loop = plant.loop_model(model)
    obs = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap3", "flap4")
    cmds = ("flap3_cmd", "flap4_cmd")
    K = np.array([[-1e-3, -1e-3, -3e-3, -3e-3, 0.1, 0.0], [-2e-3, -2e-3, -6e-3, -6e-3, 0.0, 0.2]])
    freqs = np.geomspace(0.05, 500.0, 4000)
    both = stability.analyse_loop(loop, obs, cmds, K, freqs)
    assert both.stable
    single = [stability.analyse_loop(loop, obs, (c,), K[[i]], freqs) for i, c in enumerate(cmds)]
    assert both.disk.alpha <= min(a.disk.alpha for a in single) + 1e-12


def test_a_dead_time_behind_the_accelerometers_is_the_same_accelerometer_loop():
    """train.plant.dead_time_at_sensors: the accelerometer loop (no flap feedback) is the same whether the 6
    samples of dead time sit in front of the actuator or behind the accelerometers: the same broken-loop response
    and the same closed-loop spectral radius. (With flap feedback they differ: the flap loop loses its delay.)"""
    model = toy_ase_model()
    acc_only = GAIN.copy()
    acc_only[0, 4] = 0.0
    in_front = LinearChain.of(LINEAR_ACTUATORS, 0.003, model.dt)
    behind = LinearChain.of(LINEAR_ACTUATORS.with_values(dead_time_s=None), 0.009, model.dt)
    freqs = np.array([2.0, 8.6, 25.0, 40.0])
    loops = [implementation_loop_model(model, chain) for chain in (in_front, behind)]
    L = [stability.loop_transfer(loop, acc_only, OBS, CMD[0], freqs) for loop in loops]
    np.testing.assert_allclose(L[1], L[0], rtol=1e-9)
    radius = [stability.spectral_radius(stability.closed_loop_matrix(loop, OBS, CMD, 3.0 * acc_only)) for loop in loops]
    assert radius[1] == pytest.approx(radius[0], rel=1e-9)
    with_flap = [stability.loop_transfer(loop, GAIN, OBS, CMD[0], freqs) for loop in loops]
    assert np.abs(with_flap[1] - with_flap[0]).max() > 1e-3 * np.abs(with_flap[0]).max()


def test_gain_sweep_walks_a_design_along_its_front():
    from pipeline.comparison.front import gain_sweep

    model = toy_ase_model()
    plant = linear_plant()
    loops = {u: plant.loop_model(toy_ase_model(airspeed=u)) for u in (30.0, 40.0)}
    ss = stability.static_gain_state_space(GAIN)
    freqs = np.geomspace(0.05, 500.0, 3000)
    rows = gain_sweep(ss, OBS, CMD, loops, 30.0, 8.6, freqs, factors=(0.5, 1.0, 2.0))
    at_one = [stability.analyse_loop(loops[u], OBS, CMD, GAIN, freqs) for u in (30.0, 40.0)]
    assert rows[1]["phase_margin_deg_min"] == pytest.approx(min(a.phase_margin_deg for a in at_one), rel=1e-12)
    reductions = [r["wrbm_reduction_pct"] for r in rows]
    assert reductions[0] < reductions[1] < reductions[2]        # more gain, more reduction at the mode ...
    stable = [r for r in rows if r["stable"]]
    assert all(r["phase_margin_deg_min"] is not None for r in stable)
    assert all(r["phase_margin_deg_min"] is None for r in rows if not r["stable"])
    assert model.n_states > 0
