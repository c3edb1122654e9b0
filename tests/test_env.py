"""The GLA training environment: API checks, reward by hand, batched == single copies, config validation."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from pipeline.config import compose_config, training_settings
from pipeline.control.env import GLAEnv, GLAVecEnv, staggered_offsets, training_plant
from pipeline.control.simulator import BatchedGLASimulator
from pipeline.sim.implementation import ImplementationPlant
from pipeline.control.task import task_for
from pipeline.io.errors import ConfigError
from pipeline.io.ase_model import FLAP_NAMES
from pipeline.model.toy import toy_ase_model
from pipeline.sim.actuators import PARAMETER_NAMES, ActuatorBank, ActuatorParams
from pipeline.sim.controllers import SACNumpyActor
from pipeline.sim.sensors import SensorBank

SHORT_EPISODE = ["train=sac_paper", "gust.chirp.sweep_s=0.25", "gust.chirp.duration_s=0.3", "gust.chirp.f0_hz=2.0"]


@pytest.fixture(scope="module")
def model():
    return toy_ase_model()


def make_task(model, *overrides, actuator_set="flaps34"):
    cfg = compose_config(SHORT_EPISODE + list(overrides))
    return task_for(training_settings(cfg), model.dt, actuator_set)


def test_gymnasium_and_sb3_env_checkers_pass(model):
    task = make_task(model)
    env = GLAEnv(training_plant(model, task), task)
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(GLAEnv(training_plant(model, task), task), warn=True)


def test_observation_reward_and_flaps_equal_a_dense_hand_computation(model):
    """Dense state space, the sampling convention and Eqs. 20-22 written out directly."""
    task = make_task(model, "train.reward.w_flap_total=0.3")
    env = GLAEnv(training_plant(model, task), task)
    obs, _ = env.reset(seed=0)
    iu = model.input_index(["gust_angle", "flap3_cmd", "flap4_cmd"])
    names = ["acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap3", "flap4"]
    iy = model.output_index(names)
    Ad, Bd, C, D = model.Ad, model.Bd[:, iu], model.C[iy], model.D[np.ix_(iy, iu)]
    scale = np.array([10.0] * 4 + [np.deg2rad(10.0)] * 2)
    rng = np.random.default_rng(1)
    x = np.zeros(model.n_states)
    integral = np.zeros(4)
    held = np.zeros(2)
    for k in range(task.n_steps):
        y = C @ x + D @ np.r_[task.gust[k], held]          # sampled with the previous command held
        np.testing.assert_allclose(obs, y / scale, rtol=1e-5, atol=1e-6)
        action = rng.uniform(-1, 1, size=2)
        command = np.deg2rad(10.0) * action
        x = Ad @ x + Bd @ np.r_[task.gust[k], command]
        held = command
        gust_next = task.gust[k + 1] if k + 1 < task.n_steps else 0.0
        y_next = C @ x + D @ np.r_[gust_next, held]
        acc, flaps_deg = y_next[:4], np.rad2deg(y_next[4:])
        integral += acc * model.dt
        expected = 1.0 / (1.0 + 0.1 * np.sum(acc**2) + 0.1 * np.sum(integral**2) + 0.3 / 2 * np.sum(flaps_deg**2))
        obs, r, terminated, truncated, info = env.step(action.astype(np.float32))
        # The flap path is stepped in single precision (complex64): relative errors of ~1e-6 are round-off.
        assert r == pytest.approx(expected, rel=1e-5)
        assert not terminated
        assert truncated == (k == task.n_steps - 1)
    assert info["gla"]["length"] == task.n_steps


def test_without_measured_flaps_the_observation_is_the_accelerometers_and_the_reward_keeps_the_flaps(model):
    """``train.observation.measured_flaps: false``: the policy sees the four accelerometers only (so the deployed
    loop has no flap-position feedback); the reward still penalises the flap deflections (same values as with
    the flaps observed, for the same actions)."""
    observed = make_task(model, "train.reward.w_flap_total=0.3")
    blind = make_task(model, "train.reward.w_flap_total=0.3", "train.observation.measured_flaps=false")
    assert blind.observation_names == ("acc_4a", "acc_4b", "acc_5a", "acc_5b")
    assert observed.observation_names == blind.observation_names + ("flap3", "flap4")
    np.testing.assert_array_equal(blind.observation_scale, [10.0] * 4)
    envs = [GLAEnv(training_plant(model, task), task) for task in (observed, blind)]
    first = [env.reset(seed=0)[0] for env in envs]
    assert first[1].shape == (4,) and envs[1].observation_space.shape == (4,)
    rng = np.random.default_rng(2)
    for _ in range(50):
        action = rng.uniform(-1, 1, size=2).astype(np.float32)
        (obs_a, r_a, *_), (obs_b, r_b, *_) = (env.step(action) for env in envs)
        np.testing.assert_array_equal(obs_b, obs_a[:4])
        assert r_b == r_a and r_a < 1.0


def test_reward_responds_to_accelerations_and_flaps():
    from pipeline.control.task import RewardWeights, reward

    w = RewardWeights(0.1, 0.1, 0.1)
    zero = np.zeros((1, 4))
    assert reward(zero, zero, np.zeros((1, 1)), w)[0] == 1.0
    assert reward(np.ones((1, 4)), zero, np.zeros((1, 1)), w)[0] == pytest.approx(1 / 1.4)
    assert reward(zero, zero, np.deg2rad([[2.0]]), w)[0] == pytest.approx(1 / 1.4)


def test_batched_environment_equals_single_copies_step_by_step(model):
    task = make_task(model)
    plant = training_plant(model, task)
    n = 3
    vec = GLAVecEnv([plant], task, n, stagger=True)
    offsets = staggered_offsets(n, task.n_steps)
    singles = [GLAEnv(plant, task, start_offset=int(o)) for o in offsets]
    obs_vec = vec.reset()
    obs_single = [env.reset()[0] for env in singles]
    np.testing.assert_array_equal(obs_vec, np.array(obs_single))
    rng = np.random.default_rng(2)
    n_done = 0
    for _ in range(2 * task.n_steps + 7):
        actions = rng.uniform(-1, 1, size=(n, task.n_actions)).astype(np.float32)
        vec.step_async(actions)
        obs_vec, r_vec, done_vec, infos = vec.step_wait()
        for i, env in enumerate(singles):
            obs, r, _, truncated, _ = env.step(actions[i])
            assert truncated == done_vec[i]
            assert r == pytest.approx(float(r_vec[i]), rel=1e-6)
            if truncated:
                n_done += 1
                np.testing.assert_allclose(infos[i]["terminal_observation"], obs, rtol=1e-6, atol=1e-7)
                obs, _ = env.reset()
            np.testing.assert_allclose(obs_vec[i], obs, rtol=1e-6, atol=1e-7)
    assert n_done >= 2 * n


def test_batched_step_is_one_array_operation_over_copies(model):
    """Copies with identical actions stay identical: no per-copy state leaks between rows."""
    task = make_task(model)
    vec = GLAVecEnv([training_plant(model, task)], task, 5, stagger=False)
    vec.reset()
    for _ in range(50):
        obs, reward, _, _ = vec.step(np.full((5, 2), 0.3, dtype=np.float32))
    assert np.ptp(obs, axis=0).max() == 0.0 and np.ptp(reward) == 0.0


def test_airspeed_randomisation_draws_plants_per_episode(model):
    task = make_task(model)
    fast = toy_ase_model(airspeed=50.0)
    plants = [training_plant(model, task), training_plant(fast, task)]
    vec = GLAVecEnv(plants, task, 8, stagger=False, seed=4)
    vec.reset()
    speeds = set()
    for _ in range(3 * task.n_steps):
        _, _, _, infos = vec.step(np.zeros((8, 2), dtype=np.float32))
        speeds |= {info["gla"]["airspeed"] for info in infos if "gla" in info}
    assert speeds == {30.0, 50.0}
    for _ in range(100):
        vec.step(np.zeros((8, 2), dtype=np.float32))
    # copies on different plants respond differently to the same gust, copies on the same plant identically
    y, index = vec.sim.last_outputs, vec.sim.plant_index
    for p in (0, 1):
        assert np.ptp(y[index == p], axis=0).max() == 0.0
    assert not np.allclose(y[index == 0][0], y[index == 1][0])



class _GatheringSimulator(BatchedGLASimulator):
    """The batched simulator as it stepped several plants before issue 24: a state of every copy per plant, each
    step gathering the rows of that plant's copies and scattering them back (the reference of the in-place
    stepping of each plant's own rows)."""

    def _regroup(self, copies):
        if not hasattr(self, "full"):
            self.full = [plant.initial_state(self.n_copies) for plant in self.plants]
        for z in self.full:
            z[copies] = 0.0

    def _advance(self):
        for p, plant in enumerate(self.plants):
            rows = self.plant_index == p
            self.full[p][rows] = plant.step(self.full[p][rows], self.command[rows])

    def _outputs(self, copies=None):
        rows_all = slice(None) if copies is None else copies
        command, time, index = self.command[rows_all], self.time[rows_all], self.plant_index[rows_all]
        y = np.empty((len(command), len(self.plants[0].outputs)))
        for p, plant in enumerate(self.plants):
            rows = index == p
            state = self.full[p][rows_all][rows]
            y[rows] = (plant.output(state, command[rows], time[rows]) if self._gust_response is None
                       else plant.flap_output(state, command[rows]))
        if self._gust_response is not None:
            y += self._gust_response[np.arange(self.n_copies)[rows_all], time]
        return y


@pytest.mark.parametrize("gusts", ["chirp", "mixed"])
def test_several_plants_step_their_own_rows_as_the_gathered_rows_bit_for_bit(model, gusts):
    """With airspeed randomisation each plant steps the rows of its copies in place, regrouped when a copy
    draws its next plant: observations, rewards and the plants drawn equal those of gathering and scattering
    the copies' rows of a state of every copy each step, bit for bit, over several episodes of staggered
    copies (with the actuator chain and sensor chain in the loop, and with each copy's own episode gusts)."""
    from test_gust_mix import MIXED

    task = make_task(model)
    plants = [training_plant(toy_ase_model(airspeed=u), task) for u in (30.0, 40.0, 50.0)]
    chains = ImplementationPlant(actuators=TABLE1, sensor_delay_s=0.003, sensor_noise_ms2=0.5, seed=2)
    mix = MIXED if gusts == "mixed" else None
    n = 9
    offsets = staggered_offsets(n, task.n_steps)
    sims = [cls(plants, task, n, start_offsets=offsets, implementation=chains, seed=5, gust_mix=mix)
            for cls in (BatchedGLASimulator, _GatheringSimulator)]
    rng = np.random.default_rng(3)
    first = [sim.reset() for sim in sims]
    assert first[0].tobytes() == first[1].tobytes()
    drawn = set()
    for _ in range(int(3.5 * task.n_steps)):
        action = rng.uniform(-1.0, 1.0, size=(n, 2)).astype(np.float32)
        a, b = (sim.step(action) for sim in sims)
        assert a.observation.tobytes() == b.observation.tobytes() and a.reward.tobytes() == b.reward.tobytes()
        assert np.array_equal(sims[0].plant_index, sims[1].plant_index)
        drawn |= set(sims[0].plant_index.tolist())
    assert drawn == {0, 1, 2}
    assert [len(rows) for rows in sims[0]._rows] == np.bincount(sims[0].plant_index, minlength=3).tolist()


# ---- the training plant is the simulation core's plant -----------------------------------------------------

# Limits tight enough for the small test actor's commands (about 1 deg) to meet each of them.
TABLE1 = ActuatorParams(time_constant_s=0.011, dead_time_s=0.006, position_limit_rad=np.deg2rad(0.4),
                        rate_limit_rads=np.deg2rad(30.0), backlash_rad=np.deg2rad(0.3), scaling=None,
                        flaps=("flap3", "flap4"))
ONLY = {  # one effect at a time: (actuator parameters or None, sensor delay [s], sensor noise [m/s^2])
    "none": (None, 0.0, 0.0),
    # (a lag equal to the model's own actuator lag reproduces the linear model: use a slower one)
    "lag": (TABLE1.with_values(time_constant_s=0.03, dead_time_s=None, position_limit_rad=None,
                               rate_limit_rads=None, backlash_rad=None), 0.0, 0.0),
    "dead_time": (TABLE1.with_values(time_constant_s=None, position_limit_rad=None, rate_limit_rads=None,
                                     backlash_rad=None), 0.0, 0.0),
    "rate_limit": (TABLE1.with_values(dead_time_s=None, position_limit_rad=None, backlash_rad=None), 0.0, 0.0),
    "position_limit": (TABLE1.with_values(dead_time_s=None, rate_limit_rads=None, backlash_rad=None), 0.0, 0.0),
    "backlash": (TABLE1.with_values(dead_time_s=None, position_limit_rad=None, rate_limit_rads=None), 0.0, 0.0),
    "sensor_delay": (None, 0.003, 0.0),
    "sensor_noise": (None, 0.0, 0.5),
    "all": (TABLE1, 0.003, 0.5),
}


def _closed_loop_in_env(model, task, actor, effects, seed):
    """Observations (n_t, n_obs) [physical units] of the env in closed loop with ``actor``'s mean action."""
    vec = GLAVecEnv([training_plant(model, task)], task, 1, stagger=False, implementation=effects, seed=seed)
    obs = vec.reset()
    history = [obs[0] * task.observation_scale]
    for _ in range(task.n_steps - 1):
        obs, _, _, _ = vec.step(actor.action(obs.astype(float)).astype(np.float32))
        history.append(obs[0] * task.observation_scale)
    return np.array(history)


@pytest.mark.parametrize("effect", list(ONLY))
def test_each_effect_steps_the_env_as_the_verification_engine_does(model, effect):
    """The env and :func:`pipeline.sim.engine.simulate` close the same loop (same actor, gust, actuator and sensor
    chains, same noise stream) and see the same measurements, sample by sample. The env steps the flap path in
    single precision (and feeds the actor float32 observations), hence the tolerance; each effect changes the
    measurements by far more than it (checked against the linear loop)."""
    from pipeline.sim.engine import simulate

    task = make_task(model, "gust.chirp.duration_s=0.4", "gust.chirp.sweep_s=0.35")
    actor = sac_actor(task.observation_names, task.command_names, task.observation_scale, task.max_deflection,
                      model.dt)
    params, delay, noise = ONLY[effect]
    seed = 3
    env_obs = _closed_loop_in_env(model, task, actor, ImplementationPlant(params, delay, noise), seed)

    banks = {}
    if params is not None:
        full = ActuatorParams(**{name: _four_flaps(getattr(params, name)) for name in PARAMETER_NAMES},
                              flaps=FLAP_NAMES)
        banks["actuators"] = ActuatorBank(full, model.dt, 1, 4)
    if delay or noise:
        noise_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])  # the env's noise stream
        banks["sensors"] = SensorBank(delay, noise, model.dt, 1, len(task.sensors), rng=noise_rng)
    result = simulate(model, actor, task.gust, outputs=(), engine="numpy", **banks)
    engine_obs = result.observations[0].T
    linear_obs = simulate(model, actor, task.gust, outputs=()).observations[0].T

    scale = np.abs(linear_obs).max(axis=0)
    np.testing.assert_allclose(env_obs / scale, engine_obs / scale, rtol=0, atol=2e-4)
    if effect != "none":
        assert np.abs((engine_obs - linear_obs) / scale).max() > 50 * 2e-4


def _four_flaps(value):
    """A flap3/flap4 parameter as the four-flap array of a full bank (flaps 1-2 idle, their values unused)."""
    if value is None:
        return None
    value = np.broadcast_to(np.asarray(value, dtype=float), (2,))
    return np.r_[value[:1], value[:1], value]


def sac_actor(observations, commands, scale, max_deflection, dt, seed=0) -> SACNumpyActor:
    """A SAC-shaped actor (64-32 trunk, 16 mean branch) with random weights, gain small enough to stay stable."""
    rng = np.random.default_rng(seed)
    sizes = [len(observations), 64, 32, 16, len(commands)]
    layers = [(rng.normal(0, 1 / np.sqrt(a), (a, b)), rng.normal(0, 0.05, b)) for a, b in zip(sizes[:-1], sizes[1:])]
    return SACNumpyActor(layers, scale, max_deflection, observations, commands, dt)


def effects_of(cfg, task, identified_path=None):
    """:func:`~pipeline.control.training.training_implementation` of a composed config's ``train.plant`` and ``actuators``."""
    from pipeline.control.training import training_implementation
    from pipeline.settings import ActuatorsConfig, TrainConfig, group

    return training_implementation(group(cfg.train, TrainConfig, "train").plant,
                            group(cfg.actuators, ActuatorsConfig, "actuators"), task, identified_path)


def test_training_implementation_from_config_follow_the_switches(model, tmp_path):
    task = make_task(model)
    assert effects_of(compose_config(SHORT_EPISODE), task) == ImplementationPlant.linear_model()
    cfg = compose_config(SHORT_EPISODE + ["train.plant.actuators=table1", "train.plant.backlash=false",
                                          "train.plant.sensor_noise=true"])
    effects = effects_of(cfg, task)
    assert effects.actuators.flaps == ("flap3", "flap4") and effects.actuators.backlash_rad is None
    np.testing.assert_allclose(effects.actuators.rate_limit_rads, np.deg2rad(float(cfg.actuators.rate_limit_degs)))
    assert effects.sensor_noise_ms2 == float(cfg.actuators.sensor_noise_ms2) and effects.sensor_delay_s == 0.0
    # a missing identified file is the same error as in verification: the file and the setting asking for it
    from pipeline.io.errors import MissingInputError

    with pytest.raises(MissingInputError, match=r"missing\.json.*train\.plant\.actuators=table1"):
        effects_of(compose_config(SHORT_EPISODE + ["train.plant.actuators=identified"]), task,
                   tmp_path / "missing.json")
    with pytest.raises(ConfigError, match="train.plant.actuators"):
        effects_of(compose_config(SHORT_EPISODE + ["train.plant.actuators=nonlinear"]), task)
    with pytest.raises(ConfigError, match="train.plant.lag"):
        effects_of(compose_config(SHORT_EPISODE + ["train.plant.actuators=table1", "train.plant.lag=1"]), task)
    # a scatter of an effect the training plant does not have would silently train on the nominal plant
    with pytest.raises(ConfigError, match="train.plant.scatter"):
        effects_of(compose_config(SHORT_EPISODE + ["train.plant.scatter.loop_gain_db=[-2.0,4.0]"]), task)
    with pytest.raises(ConfigError, match="train.plant.scatter.noise_scale"):
        effects_of(compose_config(SHORT_EPISODE + ["train.plant.actuators=table1",
                                                         "train.plant.scatter.noise_scale=[0.5,2.0]"]), task)


def test_dead_time_at_the_flap_measurement_delays_the_observed_flaps_by_the_dead_time(model):
    """``train.plant.dead_time_at_flap_measurement``: the observed flaps are those of the plant without it,
    ``dead time`` samples later (zeros before); the accelerometers and the reward are unchanged."""
    from pipeline.control.simulator import BatchedGLASimulator

    base = ["train.plant.actuators=table1", "train.plant.dead_time=true", "train.plant.sensor_delay=true",
            "train.plant.rate_limit=false", "train.plant.position_limit=false", "train.plant.backlash=false",
            "train.plant.dead_time_at_sensors=true"]
    task = make_task(model, *base)
    cfg_plain = compose_config(SHORT_EPISODE + base)
    cfg_delayed = compose_config(SHORT_EPISODE + base + ["train.plant.dead_time_at_flap_measurement=true"])
    plain, delayed = effects_of(cfg_plain, task), effects_of(cfg_delayed, task)
    d = int(round(float(cfg_plain.actuators.dead_time_s) / model.dt))
    assert d >= 2 and plain.flap_measurement_delay_s == 0.0
    assert delayed.flap_measurement_delay_s == pytest.approx(d * model.dt)
    sims = [BatchedGLASimulator([training_plant(model, task)], task, 2, implementation=e, seed=0) for e in (plain, delayed)]
    obs = [sim.reset() for sim in sims]
    rng = np.random.default_rng(3)
    history = [[], []]
    for _ in range(40):
        action = rng.uniform(-1, 1, size=(2, 2))
        results = [sim.step(action) for sim in sims]
        for h, r in zip(history, results):
            h.append(r.observation)
        assert np.array_equal(results[0].reward, results[1].reward)
    a, b = (np.array(h) for h in history)           # (steps, copies, n_obs)
    np.testing.assert_array_equal(b[:, :, :4], a[:, :, :4])
    np.testing.assert_allclose(b[d:, :, 4:], a[:-d, :, 4:], rtol=0, atol=1e-12)
    assert np.all(b[:d - 1, :, 4:] == 0.0) and np.any(a[:d, :, 4:] != 0.0)
    with pytest.raises(ConfigError, match="train.plant.dead_time_at_flap_measurement"):
        compose_config(SHORT_EPISODE + ["train.plant.dead_time_at_sensors=false",
                                        "train.plant.dead_time_at_flap_measurement=true"])


@pytest.mark.parametrize("override, key", [
    ("train.actuator_sets.flap4=[flap5]", "train.actuator_sets.flap4"),
    ("train.observation.acceleration_scale_ms2=0", "train.observation.acceleration_scale_ms2"),
    ("train.observation.flap_scale_deg=0", "train.observation.flap_scale_deg"),
    ("train.episode_s=0.2", "train.episode_s"),
    ("train.actuator_set=flap7", "train.actuator_set"),
    ("train.observation.sensors=[acc_9z]", "train.observation.sensors"),
])
def test_bad_config_fails_naming_the_key(model, override, key):
    with pytest.raises(ConfigError) as excinfo:   # at composition (pipeline/settings) or when the task is built
        task_for(training_settings(compose_config(SHORT_EPISODE + [override])), model.dt)
    assert key in str(excinfo.value)


def test_default_config_is_the_paper_task(model):
    cfg = compose_config()
    task = task_for(training_settings(cfg), model.dt)
    assert task.observation_names == ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")
    assert task.n_steps == 55_000
    assert task.max_deflection == pytest.approx(0.17453, abs=1e-5)
    assert task.reward.flap == pytest.approx(0.1)
    training_amplitude = np.deg2rad(cfg.train.chirp_amplitude_deg)
    assert np.all(task.gust[50_000:] == 0.0)
    assert np.abs(task.gust[:50_000]).max() == pytest.approx(training_amplitude, rel=1e-3)
    assert task_for(training_settings(cfg), model.dt, "flaps1234").reward.flap == pytest.approx(0.025)


def test_training_chirp_amplitude_falls_back_to_the_verification_chirp(model):
    cfg = compose_config(["train.chirp_amplitude_deg=null"])
    task = task_for(training_settings(cfg), model.dt)
    assert np.abs(task.gust).max() == pytest.approx(np.deg2rad(cfg.gust.chirp.amplitude_deg), rel=1e-3)


# ---- actions that must not reach the plant (issue 14, finding 9; a wrong shape gave a matmul error) ----------
@pytest.mark.parametrize("bad, words", [
    (np.nan, "finite"), (np.inf, "finite"), (-np.inf, "finite"),
])
def test_non_finite_actions_raise_before_they_reach_the_plant(model, bad, words):
    task = make_task(model)
    vec = GLAVecEnv([training_plant(model, task)], task, 3, stagger=False)
    vec.reset()
    actions = np.zeros((3, task.n_actions), dtype=np.float32)
    actions[1, 0] = bad
    with pytest.raises(ValueError, match=rf"action: expected {words}.*copy 1, action 0"):
        vec.step(actions)
    obs, reward, _, _ = vec.step(np.zeros((3, task.n_actions), dtype=np.float32))  # the env is still usable
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
    single = GLAEnv(training_plant(model, task), task)
    single.reset(seed=0)
    with pytest.raises(ValueError, match=words):
        single.step(np.full(task.n_actions, bad, dtype=np.float32))


def test_a_wrong_action_shape_names_the_expected_shape(model):
    task = make_task(model)  # flaps34: two actions
    vec = GLAVecEnv([training_plant(model, task)], task, 2, stagger=False)
    vec.reset()
    with pytest.raises(ValueError, match=r"action: expected shape \(2, 2\).*found \(2, 3\)"):
        vec.step(np.zeros((2, 3), dtype=np.float32))
    single = GLAEnv(training_plant(model, task), task)
    single.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(1, 2\)"):
        single.step(np.zeros(4, dtype=np.float32))


def test_effect_scatter_draws_each_episode_within_its_spread(model):
    """Domain randomisation: each copy's episode has its own tau and noise level, inside the configured range;
    with zero spread the env is the nominal one, number for number."""
    from pipeline.sim.scatter import EffectScatter

    task = make_task(model)
    nominal = ImplementationPlant(TABLE1, 0.003, 0.5)
    scattered = ImplementationPlant(TABLE1, 0.003, 0.5, scatter=EffectScatter(time_constant=0.3, noise_scale=(0.0, 2.0),
                                                                  loop_gain_db=(-3.0, 6.0)))
    vec = GLAVecEnv([training_plant(model, task)], task, 16, stagger=False, implementation=scattered, seed=1)
    tau = -task.dt / np.log(vec.sim._actuators._pole)             # per copy and flap
    assert tau.shape == (16, 2) and np.all(np.abs(tau / 0.011 - 1.0) <= 0.3 + 1e-12) and np.ptp(tau) > 0.002
    gain_db = 20 * np.log10(vec.sim._actuators._scaling)
    assert np.all((gain_db >= -3.0 - 1e-9) & (gain_db <= 6.0 + 1e-9)) and np.ptp(gain_db) > 4.0
    scale = vec.sim._sensors._noise_scale
    assert np.all((scale >= 0.0) & (scale <= 2.0)) and np.ptp(scale) > 0.5
    first_draw = tau.copy()
    vec.reset()
    for _ in range(task.n_steps):                                  # every copy finishes one episode
        vec.step(np.zeros((16, 2), dtype=np.float32))
    assert not np.allclose(-task.dt / np.log(vec.sim._actuators._pole), first_draw)  # redrawn for episode 2

    actor = sac_actor(task.observation_names, task.command_names, task.observation_scale, task.max_deflection,
                      model.dt)
    zero_spread = ImplementationPlant(TABLE1, 0.003, 0.5, scatter=EffectScatter())
    np.testing.assert_array_equal(_closed_loop_in_env(model, task, actor, zero_spread, 2),
                                  _closed_loop_in_env(model, task, actor, nominal, 2))


# ---- delay scatter: whole samples added to the nominal delays, through the core's chains ------------------------
def _closed_loop_copies(model, task, actor, effects, n_copies, seed):
    """Observations (n_t, n_copies, n_obs) [physical units] of n copies in closed loop with ``actor``, and the env."""
    vec = GLAVecEnv([training_plant(model, task)], task, n_copies, stagger=False, implementation=effects, seed=seed)
    obs = vec.reset()
    history = [obs * task.observation_scale]
    for _ in range(task.n_steps - 1):
        obs, _, _, _ = vec.step(actor.action(obs.astype(float)).astype(np.float32))
        history.append(obs * task.observation_scale)
    return np.array(history), vec


@pytest.mark.parametrize("which", ["dead_time", "sensor_delay"])
def test_delay_scatter_steps_each_copy_as_the_verification_engine_with_that_delay(model, which):
    """Each copy's drawn delay (nominal + lo..hi samples) gives the measurements that the verification engine
    gives with an actuator (sensor) chain of that delay: same core, same numbers (to the env's float32 flap path,
    as in the one-effect test above)."""
    from pipeline.sim.scatter import EffectScatter
    from pipeline.sim.engine import simulate

    task = make_task(model, "gust.chirp.duration_s=0.4", "gust.chirp.sweep_s=0.35")
    actor = sac_actor(task.observation_names, task.command_names, task.observation_scale, task.max_deflection,
                      model.dt)
    if which == "dead_time":
        params = ONLY["dead_time"][0]                                   # 6 ms = 6 samples nominal
        effects = ImplementationPlant(params, 0.0, 0.0, scatter=EffectScatter(dead_time_steps=(-4, 5)))
    else:
        params = None
        effects = ImplementationPlant(None, 0.003, 0.0, scatter=EffectScatter(sensor_delay_steps=(-3, 4)))
    n = 10
    env_obs, vec = _closed_loop_copies(model, task, actor, effects, n, seed=4)
    if which == "dead_time":
        drawn = vec.sim._actuators.delay_samples                       # (copies, flaps): one number per copy
        assert drawn.shape == (n, 2) and np.all(drawn[:, 0] == drawn[:, 1])
        drawn = drawn[:, 0]
        assert np.all((drawn >= 2) & (drawn <= 11))
    else:
        drawn = vec.sim._sensors.run_delay_samples
        assert np.all((drawn >= 0) & (drawn <= 7))
    assert len(set(drawn.tolist())) >= 4                                 # they do scatter
    scale = None
    for i, d in enumerate(drawn):
        banks = {}
        if params is not None:
            full = ActuatorParams(**{name: _four_flaps(getattr(params, name)) for name in PARAMETER_NAMES},
                                  flaps=FLAP_NAMES).with_values(dead_time_s=np.full(4, d * model.dt))
            banks["actuators"] = ActuatorBank(full, model.dt, 1, 4)
        else:
            banks["sensors"] = SensorBank(d * model.dt, 0.0, model.dt, 1, len(task.sensors))
        engine_obs = simulate(model, actor, task.gust, outputs=(), engine="numpy", **banks).observations[0].T
        scale = np.abs(engine_obs).max(axis=0) if scale is None else scale
        np.testing.assert_allclose(env_obs[:, i] / scale, engine_obs / scale, rtol=0, atol=2e-4)
    # and the delays differ in what they do: the longest and shortest drawn delay are far apart
    longest, shortest = np.argmax(drawn), np.argmin(drawn)
    assert np.abs((env_obs[:, longest] - env_obs[:, shortest]) / scale).max() > 50 * 2e-4


def test_zero_delay_scatter_is_the_nominal_env_number_for_number(model):
    from pipeline.sim.scatter import EffectScatter

    task = make_task(model)
    actor = sac_actor(task.observation_names, task.command_names, task.observation_scale, task.max_deflection,
                      model.dt)
    nominal = ImplementationPlant(TABLE1, 0.003, 0.5)
    zero = ImplementationPlant(TABLE1, 0.003, 0.5, scatter=EffectScatter(dead_time_steps=(0, 0), sensor_delay_steps=(0, 0)))
    np.testing.assert_array_equal(_closed_loop_copies(model, task, actor, zero, 3, 2)[0],
                                  _closed_loop_copies(model, task, actor, nominal, 3, 2)[0])
    # a scatter fixed at +2 samples is the nominal env with the delays 2 samples longer
    plus = ImplementationPlant(TABLE1, 0.003, 0.5, scatter=EffectScatter(dead_time_steps=(2, 2), sensor_delay_steps=(2, 2)))
    longer = ImplementationPlant(TABLE1.with_values(dead_time_s=0.008), 0.005, 0.5)
    np.testing.assert_array_equal(_closed_loop_copies(model, task, actor, plus, 3, 2)[0],
                                  _closed_loop_copies(model, task, actor, longer, 3, 2)[0])


@pytest.mark.parametrize("overrides, key", [
    (["train.plant.scatter.dead_time_steps=[0,2]"], "train.plant.scatter.dead_time_steps"),          # linear plant
    (["train.plant.actuators=table1", "train.plant.dead_time=false", "train.plant.scatter.dead_time_steps=[0,2]"],
     "train.plant.scatter.dead_time_steps"),                                                          # switched off
    (["train.plant.actuators=table1", "train.plant.scatter.dead_time_steps=[-7,2]"],
     "train.plant.scatter.dead_time_steps"),                                                          # below 0 s
    (["train.plant.scatter.sensor_delay_steps=[0,2]"], "train.plant.scatter.sensor_delay_steps"),    # no delay
    (["train.plant.sensor_delay=true", "train.plant.scatter.sensor_delay_steps=[-4,0]"],
     "train.plant.scatter.sensor_delay_steps"),
])
def test_a_delay_scatter_without_its_delay_is_a_config_error(model, overrides, key):
    task = make_task(model)
    with pytest.raises(ConfigError) as excinfo:
        effects_of(compose_config(SHORT_EPISODE + overrides), task)
    assert key in str(excinfo.value)


@pytest.mark.parametrize("override, key", [
    ("train.plant.scatter.dead_time_steps=[2,1]", "train.plant.scatter.dead_time_steps"),
    ("train.plant.scatter.dead_time_steps=[0.5,1]", "train.plant.scatter.dead_time_steps"),
    ("train.plant.scatter.sensor_delay_steps=[0,1,2]", "train.plant.scatter.sensor_delay_steps"),
])
def test_bad_delay_scatter_values_name_their_key(override, key):
    with pytest.raises(ConfigError) as excinfo:
        compose_config(SHORT_EPISODE + [override])
    assert key in str(excinfo.value)


def test_the_collection_window_sums_what_the_copies_collected_across_episode_ends(model):
    """The training curve's window (simulator.take_window) over a group of copies: the sum of their step rewards
    and the peak-to-peak WRBM / acc_5a over all their samples since the window was last taken; episode ends (the
    staggered copies end theirs at different steps) do not clear it, and taking it starts a new one."""
    task = make_task(model, actuator_set="flap4")
    vec = GLAVecEnv([training_plant(model, task)], task, 6)
    sim = vec.sim
    sim.reset()
    rng = np.random.default_rng(3)
    i_wrbm, i_acc = sim._i_wrbm, sim._i_mon
    rewards, wrbm, acc, ended = [], [], [], 0
    for _ in range(task.n_steps // 2 + 7):                      # half an episode per copy: some copies end one
        result = sim.step(rng.uniform(-1.0, 1.0, size=(6, task.n_actions)))
        rewards.append(result.reward), wrbm.append(sim.last_outputs[:, i_wrbm].copy())
        acc.append(sim.last_outputs[:, i_acc].copy())
        ended += len(result.finished)
    assert ended > 0
    rewards, wrbm, acc = np.array(rewards), np.array(wrbm), np.array(acc)
    group = np.array([1, 2, 4])
    window = sim.take_window(group)
    assert window["steps"] == 3 * len(rewards)
    assert window["reward"] == pytest.approx(rewards[:, group].sum(), rel=1e-12)
    assert window["wrbm_p2p"] == pytest.approx(np.ptp(wrbm[:, group]), rel=1e-12)
    assert window["acc_5a_p2p"] == pytest.approx(np.ptp(acc[:, group]), rel=1e-12)
    assert sim.take_window(group)["steps"] == 0                 # taken: a new window
    assert sim.take_window()["steps"] == 3 * len(rewards)       # the other copies' window is untouched
