"""The compiled closed loop (numba) against the numpy loop: same plant, blocks, noise, schedules and events.

With float64 controllers (static gain, state space) the two engines differ only in the order of summations, so
they agree to ~1e-13; the SAC actor is a float32 network in both, so there they agree to float32 round-off.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.sim.actuators import ActuatorBank, ActuatorParams
from pipeline.sim.sensors import SensorBank
from pipeline.sim.controllers import LinearStateSpaceController, StaticGainController
from pipeline.sim.controllers import SACNumpyActor
from pipeline.io.ase_model import ASEModel, load_ase_model
from pipeline.model.toy import toy_ase_model
from pipeline.sim.engine import OFF, rate_limit_event, simulate

OBS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")
OUTPUTS = ("Mx", "acc_5a", "flap3", "flap4")
DT = 1e-3
REAL_MODEL = Path(__file__).resolve().parents[1] / "data" / "models" / "ase_30ms.nc"

# every block on, different per flap; flap 1 without rate limit, flap 2 without backlash
PARAMS = ActuatorParams(
    time_constant_s=np.array([0.011, 0.012, 0.010, 0.011]),
    dead_time_s=np.array([0.006, 0.004, 0.006, 0.005]),
    position_limit_rad=np.radians([10.0, 10.0, 0.6, 0.7]),
    rate_limit_rads=np.radians([np.inf, 80.0, 60.0, 50.0]),
    backlash_rad=np.radians([0.2, 0.0, 0.3, 0.2]),
    scaling=np.array([1.0, 0.95, 1.05, 0.9]),
)
EVENTS = (rate_limit_event(1.5, "flap4", np.radians(20.0)), rate_limit_event(2.2, "flap2", np.inf),
          rate_limit_event(2.2005, "flap1", np.radians(30.0)))


def toy_with_feedthrough() -> ASEModel:
    """The toy model with a flap-command feed-through to two accelerometers (as real models have)."""
    model = toy_ase_model()
    D = model.D.copy()
    for name in ("acc_4a", "acc_5a"):
        D[model.output_index(name), model.input_index("flap4_cmd")] = 3.0
    return ASEModel(**{**model.__dict__, "D": D})


def gusts(n_t: int, freqs=(8.6, 5.0, 12.0), amplitudes_deg=(2.0, 1.0, 3.0)) -> np.ndarray:
    t = np.arange(n_t) * DT
    return np.stack([np.radians(a) * np.sin(2 * np.pi * f * t) for f, a in zip(freqs, amplitudes_deg)])


def sac_actor(observations, commands, seed: int) -> SACNumpyActor:
    """A SAC-shaped actor (64-32 trunk, 16 mean branch) with random weights, gain small enough to stay stable."""
    rng = np.random.default_rng(seed)
    sizes = [len(observations), 64, 32, 16, len(commands)]
    layers = [(rng.normal(0, 1 / np.sqrt(a), (a, b)), rng.normal(0, 0.05, b)) for a, b in zip(sizes[:-1], sizes[1:])]
    scale = np.array([5.0 if n.startswith("acc") else 0.02 for n in observations])
    return SACNumpyActor(layers, scale, np.radians(3.0), observations, commands, DT)


def banks(n_runs: int, seed: int, quantisation=None):
    return (ActuatorBank(PARAMS, DT, n_runs, 4),
            SensorBank(0.003, 0.5, DT, n_runs, 4, rng=seed, quantisation=quantisation))


def both_engines(model, controllers, gust, schedule=None, events=EVENTS, quantisation=None):
    """Run the numpy and the compiled engine on fresh, identical banks: (results, banks) per engine."""
    out = {}
    for engine in ("numpy", "compiled"):
        actuators, sensors = banks(gust.shape[0], seed=7, quantisation=quantisation)
        result = simulate(model, controllers, gust, outputs=OUTPUTS, actuators=actuators, sensors=sensors,
                          schedule=schedule, actuator_events=events, engine=engine)
        assert result.info["engine"] == engine
        out[engine] = (result, actuators, sensors)
    return out


def assert_same_histories(a, b, tol):
    """Every history of two results equal to ``tol`` relative to the largest value of its channel."""
    for name in ("outputs", "flap_commands", "flap_inputs", "observations"):
        x, y = getattr(a, name), getattr(b, name)
        scale = np.maximum(np.abs(x).max(axis=(0, 2), keepdims=True), 1e-300)
        np.testing.assert_allclose(y / scale, x / scale, rtol=0, atol=tol, err_msg=name)


def test_linear_controllers_with_every_block_schedules_events_noise():
    model = toy_with_feedthrough()
    n_t = 3000
    gain = StaticGainController([[-2e-3, -1e-3, -4e-3, -2e-3, 0.1]], OBS, ("flap4_cmd",), DT, np.radians(1.0))
    rng = np.random.default_rng(1)
    state_space = LinearStateSpaceController(  # sampled at 2 ms, clipped, with anti-windup
        A=np.diag([0.9, 0.5]), B=rng.normal(0, 1e-2, (2, 4)), C=rng.normal(0, 1, (2, 2)),
        D=rng.normal(0, 2e-3, (2, 4)), E=rng.normal(0, 0.1, (2, 2)), observation_names=OBS[:4],
        command_names=("flap3_cmd", "flap4_cmd"), dt=2 * DT, command_limit=np.radians(0.8))
    # sequential activation with OFF segments, switching at odd samples (mid-hold for the 2 ms controller)
    schedule = np.stack([np.repeat([OFF, 0, 1, OFF], [501, 1000, 1000, 499]),
                         np.repeat([1, OFF, 0], [1201, 799, 1000]),
                         np.zeros(n_t, int)])
    runs = both_engines(model, [gain, state_space], gusts(n_t), schedule=schedule, quantisation=0.01)
    (ref, ref_bank, ref_sensors), (fast, fast_bank, fast_sensors) = runs["numpy"], runs["compiled"]
    assert_same_histories(ref, fast, tol=1e-10)
    # the blocks are really exercised: clipped commands, position and rate limits reached
    assert np.isclose(np.abs(ref.flap_commands[:, 3]).max(), np.radians(1.0))
    assert np.abs(ref.flap_commands[:, 2]).max() == pytest.approx(np.radians(0.8))
    flap4 = ref.output("flap4")
    assert np.abs(flap4).max() == pytest.approx(np.radians(0.7 - 0.1))
    rate = np.abs(np.diff(flap4[:, 1600:], axis=1)).max() / DT
    assert rate == pytest.approx(np.radians(20.0), rel=1e-9)  # the event's reduced rate limit
    # same noise stream drawn, same rate limits left in the bank
    assert fast_sensors.rng.bit_generator.state == ref_sensors.rng.bit_generator.state
    np.testing.assert_array_equal(fast_bank.rate_limit_rads, ref_bank.rate_limit_rads)


@pytest.mark.parametrize("case", ["one_actor_bool_schedule", "two_actors_per_run_schedule"])
def test_sac_actors_agree_to_float32_round_off(case):
    model = toy_with_feedthrough()
    n_t = 3000
    flap4 = sac_actor(OBS, ("flap4_cmd",), seed=0)
    if case == "one_actor_bool_schedule":
        controllers, schedule = flap4, np.arange(n_t) % 1000 < 700  # on, off, on, ...
    else:
        flaps34 = sac_actor(OBS[:4] + ("flap3", "flap4"), ("flap3_cmd", "flap4_cmd"), seed=1)
        controllers = [flap4, flaps34]
        schedule = np.stack([np.full(n_t, OFF), np.repeat([0, 1], n_t // 2), np.repeat([1, OFF], n_t // 2)])
    runs = both_engines(model, controllers, gusts(n_t), schedule=schedule)
    ref, fast = runs["numpy"][0], runs["compiled"][0]
    assert np.abs(ref.flap_commands).max() > np.radians(0.3)  # the actors do act
    assert_same_histories(ref, fast, tol=2e-5)


def test_open_loop_gust_response_compiled_matches_lfilter():
    model = toy_with_feedthrough()
    gust = gusts(2000)
    ref = simulate(model, None, gust, outputs=OUTPUTS + ("acc_4a",), engine="numpy")
    fast = simulate(model, None, gust, outputs=OUTPUTS + ("acc_4a",))
    assert fast.info["engine"] == "compiled"
    assert_same_histories(ref, fast, tol=1e-12)


@pytest.mark.skipif(not REAL_MODEL.exists(), reason="needs the assembled 30 m/s model (dvc repro assemble)")
def test_real_model_with_sac_actor_and_every_block():
    model = load_ase_model(REAL_MODEL)
    n_t = 2000
    runs = both_engines(model, sac_actor(OBS, ("flap4_cmd",), seed=2), gusts(n_t)[:2])
    ref, fast = runs["numpy"][0], runs["compiled"][0]
    assert np.abs(ref.flap_commands).max() > np.radians(0.3)
    assert_same_histories(ref, fast, tol=2e-5)


def test_engine_selection_and_fallback():
    model = toy_ase_model()
    gust = gusts(200)[:1]

    class HandWritten:
        observation_names, command_names, dt = OBS, ("flap4_cmd",), DT

        def reset(self, n_runs):
            pass

        def __call__(self, obs):
            return 1e-3 * obs[:, :1]

    actor = sac_actor(OBS, ("flap4_cmd",), seed=0)
    assert simulate(model, actor, gust).info["engine"] == "compiled"
    assert simulate(model, actor, gust, engine="numpy").info["engine"] == "numpy"
    assert simulate(model, HandWritten(), gust).info["engine"] == "numpy"
    with pytest.raises(ValueError, match="HandWritten declares no compiled form"):
        simulate(model, HandWritten(), gust, engine="compiled")

    class ScaledActor(type(actor)):
        """Changes what the actor does; must not run as the parent's compiled copy."""

        def __call__(self, obs):
            return 0.5 * super().__call__(obs)

    scaled = ScaledActor(actor.layers, actor.observation_scale, actor.max_deflection, actor.observation_names,
                         actor.command_names, actor.dt)
    assert simulate(model, scaled, gust).info["engine"] == "numpy"
    with pytest.raises(ValueError, match="ScaledActor declares no compiled form"):
        simulate(model, scaled, gust, engine="compiled")
    probe = (0.1, lambda bank: None)  # an arbitrary callable: only the numpy loop can run it
    result = simulate(model, actor, gust, actuators=ActuatorBank(PARAMS, DT, 1, 4), actuator_events=[probe])
    assert result.info["engine"] == "numpy"
    with pytest.raises(ValueError, match="engine must be one of"):
        simulate(model, actor, gust, engine="fast")


def test_a_sensor_bank_on_rows_of_a_larger_stream_measures_those_rows():
    """``SensorBank(stream_rows=(n, rows))`` adds the noise that rows ``rows`` of an ``n``-run bank on the same
    generator add, sample after sample (the blocks of :meth:`SensorBank.step` and the compiled loop's
    :meth:`SensorBank.draw_noise` alike), and leaves the generator where that bank does."""
    whole, part = SensorBank(0.003, 0.5, DT, 3, 4, rng=5), SensorBank(0.003, 0.5, DT, 2, 4, rng=5,
                                                                      stream_rows=(3, [2, 0]))
    values = np.random.default_rng(0).normal(size=(1500, 3, 4))
    for k in range(1500):                   # more than one noise block
        np.testing.assert_array_equal(part.step(values[k, [2, 0]]), whole.step(values[k])[[2, 0]])
    assert part.rng.bit_generator.state == whole.rng.bit_generator.state
    drawn = SensorBank(0.003, 0.5, DT, 2, 4, rng=5, stream_rows=(3, [2, 0])).draw_noise(1500)
    np.testing.assert_array_equal(drawn, SensorBank(0.003, 0.5, DT, 3, 4, rng=5).draw_noise(1500)[:, [2, 0]])
    with pytest.raises(ValueError, match="stream rows"):
        SensorBank(0.003, 0.5, DT, 2, 4, rng=5, stream_rows=(3, [0, 3]))


def test_a_compiled_batch_simulated_in_parts_gives_the_runs_of_the_whole_batch():
    """The compiled loop steps each run on its own, so a batch simulated in parts -- some runs alone, each with
    its noise of the whole batch (``stream_rows``) -- gives the whole batch's runs bit for bit. (The numpy loop
    multiplies all runs' states at once; there the parts agree to round-off only.)"""
    model = toy_with_feedthrough()
    n_t = 1500
    actor = sac_actor(OBS, ("flap4_cmd",), seed=3)
    gust = gusts(n_t)
    schedule = np.stack([np.full(n_t, OFF), np.zeros(n_t, int), np.repeat([OFF, 0], [400, n_t - 400])])

    def run(rows=None):
        n_runs = 3 if rows is None else len(rows)
        sensors = SensorBank(0.003, 0.5, DT, n_runs, 4, rng=5, stream_rows=None if rows is None else (3, rows))
        result = simulate(model, actor, gust if rows is None else gust[rows], outputs=OUTPUTS,
                          actuators=ActuatorBank(PARAMS, DT, n_runs, 4), sensors=sensors,
                          schedule=schedule if rows is None else schedule[rows], engine="compiled")
        return result, sensors.rng.bit_generator.state

    (whole, after_whole), (part, after_part) = run(), run([2, 1])
    for name in ("outputs", "flap_commands", "flap_inputs", "observations"):
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[[2, 1]], err_msg=name)
    assert after_part == after_whole
    assert np.abs(part.flap_commands).max() > np.radians(0.3)        # the actor acts


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_the_gust_memo_changes_no_result_and_keeps_each_response(engine):
    """``simulate(gust_memo=...)``: the same histories as without, each distinct (model, signals, gust row)
    response kept once and reused by a later batch that shares rows; on either engine."""
    model = toy_with_feedthrough()
    gain = StaticGainController([[-2e-3, -1e-3, -4e-3, -2e-3, 0.1]], OBS, ("flap4_cmd",), DT, np.radians(1.0))
    gust = gusts(1200)
    memo: dict = {}
    for batch in (gust[[0, 1, 0]], gust[[2, 1]]):
        plain = simulate(model, gain, batch, outputs=OUTPUTS, engine=engine)
        memoised = simulate(model, gain, batch, outputs=OUTPUTS, gust_memo=memo, engine=engine)
        np.testing.assert_array_equal(memoised.outputs, plain.outputs)
        np.testing.assert_array_equal(memoised.observations, plain.observations)
    assert len(memo) == 3                                             # rows 0, 1 and 2, once each
