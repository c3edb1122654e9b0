"""Gust-mix randomisation of the training episodes (train.gust_mix, pipeline/control/gust_mix.py)."""

import numpy as np
import pytest

from pipeline.config import compose_config, training_settings
from pipeline.control.env import GLAVecEnv, training_plant
from pipeline.control.gust_mix import (GustMix, HarmonicMix, InitialStateMix, OneMinusCosMix, draw_episode_gust,
                                       gust_mix_from_config)
from pipeline.control.simulator import BatchedGLASimulator
from pipeline.sim.implementation import ImplementationPlant
from pipeline.control.task import task_for
from pipeline.io.errors import ConfigError
from pipeline.model.toy import toy_ase_model
from pipeline.settings import TrainConfig, group
from pipeline.sim.gusts import harmonic, one_minus_cos
from pipeline.sim.plant import modal_form

SHORT = ["gust.chirp.sweep_s=0.25", "gust.chirp.duration_s=0.3", "gust.chirp.f0_hz=2.0"]
MIXED = GustMix(chirp_amplitude_scale=(0.5, 2.0), calm_probability=0.2,
                one_minus_cos=OneMinusCosMix(0.25, (0.5, 2.5), (0.1, 0.3), 0.1),
                harmonic=HarmonicMix(0.25, (5.0, 30.0), (0.1, 0.2), 0.12),
                initial_state=InitialStateMix(0.3, 0.2, 0.05))


@pytest.fixture(scope="module")
def model():
    return toy_ase_model()


@pytest.fixture(scope="module")
def task(model):
    return task_for(training_settings(compose_config(SHORT)), model.dt, "flap4")


def _rollout(model, task, n_copies=4, gust_mix=None, effects=None, seed=0, n_steps=None, actions=0.3):
    """Observations and rewards (n_t, n_copies, ...) of a fixed-action rollout over ``n_steps`` (default 2.5
    episodes), staggered starts, and the env."""
    vec = GLAVecEnv([training_plant(model, task)], task, n_copies, stagger=True, implementation=effects, seed=seed,
                    gust_mix=gust_mix)
    obs, rewards = [vec.reset()], []
    t = np.arange(n_steps or int(2.5 * task.n_steps))
    for k in t:
        a = actions * np.sin(0.05 * k + np.arange(n_copies))[:, None].astype(np.float32)
        o, r, _, _ = vec.step(a)
        obs.append(o)
        rewards.append(r)
    return np.array(obs), np.array(rewards), vec


def test_with_every_option_off_the_env_is_todays(model, task):
    """The default config's mix is inactive (no stream, no per-copy response: today's code path), and the mixed
    path drawing the chirp at its own amplitude gives today's observations and rewards bit for bit."""
    cfg = compose_config(SHORT)
    default = gust_mix_from_config(group(cfg.train, TrainConfig, "train").gust_mix, model.dt)
    assert not default.active
    effects = ImplementationPlant(sensor_delay_s=0.003, sensor_noise_ms2=0.5)
    today_obs, today_rew, today = _rollout(model, task, effects=effects)
    off_obs, off_rew, off = _rollout(model, task, gust_mix=default, effects=effects)
    assert off.sim.episode_gusts is None and off.sim._gust_response is None
    np.testing.assert_array_equal(off_obs, today_obs)
    np.testing.assert_array_equal(off_rew, today_rew)
    # an active mix that draws the chirp at a factor of exactly 1 and (almost surely) never an initial state: the
    # per-copy response path, same numbers
    unit = GustMix(initial_state=InitialStateMix(1e-300, 0.2, 0.1))
    assert unit.active
    unit_obs, unit_rew, mixed = _rollout(model, task, gust_mix=unit, effects=effects)
    assert mixed.sim._gust_response is not None and all(g.kind == "chirp" for g in mixed.sim.episode_gusts)
    np.testing.assert_array_equal(unit_obs, today_obs)
    np.testing.assert_array_equal(unit_rew, today_rew)


def test_gust_mix_with_a_fixed_seed_is_reproducible(model, task):
    first_obs, first_rew, first = _rollout(model, task, gust_mix=MIXED, seed=3)
    again_obs, again_rew, again = _rollout(model, task, gust_mix=MIXED, seed=3)
    np.testing.assert_array_equal(first_obs, again_obs)
    np.testing.assert_array_equal(first_rew, again_rew)
    for a, b in zip(first.sim.episode_gusts, again.sim.episode_gusts):
        assert a.kind == b.kind
        np.testing.assert_array_equal(a.angle(task.gust), b.angle(task.gust))
    other_obs, _, _ = _rollout(model, task, gust_mix=MIXED, seed=4)
    assert not np.array_equal(other_obs, first_obs)


def test_each_episode_gust_lies_in_its_configured_ranges(task):
    """Many draws: kinds at their probabilities; every drawn value inside its range; the gust histories are the
    simulation core's signals with those values (1-cos: Eq. 10, peak 2 alpha_hat; harmonic segments)."""
    rng = np.random.default_rng(0)
    n_steps, dt, airspeed = task.n_steps, task.dt, 30.0
    draws = [draw_episode_gust(MIXED, rng, n_steps, dt, airspeed) for _ in range(2000)]
    kinds = [d.kind for d in draws]
    for kind, p in (("one_minus_cos", 0.25), ("harmonic", 0.25), ("calm", 0.2), ("chirp", 0.3)):
        assert kinds.count(kind) / len(draws) == pytest.approx(p, abs=0.04)
    assert np.mean([d.preroll is not None for d in draws]) == pytest.approx(0.3, abs=0.04)
    for d in draws:
        angle = d.angle(task.gust)
        assert angle.shape == (n_steps,)
        if d.kind == "chirp":
            assert 0.5 <= d.chirp_scale <= 2.0
            np.testing.assert_array_equal(angle, d.chirp_scale * task.gust)
        elif d.kind == "calm":
            assert d.chirp_scale == 0.0 and not np.any(angle)
        elif d.kind == "one_minus_cos":
            p = d.parameters
            assert len(p["gradient_m"]) == 3                                  # one gust per 0.1 s of 0.3 s
            assert np.all((p["gradient_m"] >= 0.5) & (p["gradient_m"] <= 2.5))
            assert np.all((p["amplitude_rad"] >= np.deg2rad(0.1)) & (p["amplitude_rad"] <= np.deg2rad(0.3)))
            rebuilt = sum(one_minus_cos(n_steps, dt, airspeed, h, a, s)
                          for h, a, s in zip(p["gradient_m"], p["amplitude_rad"], p["start_s"]))
            np.testing.assert_array_equal(angle, rebuilt)
            assert angle.max() <= 2 * p["amplitude_rad"].max() + 1e-15
        else:
            p = d.parameters
            assert np.all((p["frequency_hz"] >= 5.0) & (p["frequency_hz"] <= 30.0))
            assert np.all((p["amplitude_rad"] >= np.deg2rad(0.1)) & (p["amplitude_rad"] <= np.deg2rad(0.2)))
            segment = int(round(0.12 / dt))
            for i, (f, a) in enumerate(zip(p["frequency_hz"], p["amplitude_rad"])):
                part = angle[i * segment:(i + 1) * segment]
                np.testing.assert_array_equal(part, harmonic(segment, dt, f, a)[:len(part)])
        if d.preroll is not None:
            assert len(d.preroll) == 50 and np.std(d.preroll) == pytest.approx(np.deg2rad(0.2), rel=0.5)


def test_a_calm_episode_has_zero_gust_and_a_random_initial_state_decays_freely(model, task):
    calm = GustMix(calm_probability=1.0)
    obs, rewards, vec = _rollout(model, task, n_copies=3, gust_mix=calm, actions=0.0, n_steps=task.n_steps)
    assert all(g.kind == "calm" for g in vec.sim.episode_gusts)
    assert not np.any(vec.sim._gust_response) and not np.any(obs) and np.all(rewards == 1.0)
    # calm air from a random initial state: the response is the pre-roll's, as the core's own recursion gives it
    start = GustMix(calm_probability=1.0, initial_state=InitialStateMix(1.0, 0.2, 0.1))
    sim = BatchedGLASimulator([training_plant(model, task)], task, 2, gust_mix=start, seed=5)
    first = sim.reset()
    assert np.abs(first).max() > 0
    episode = sim.episode_gusts[0]
    record = np.concatenate([episode.preroll, np.zeros(task.n_steps)])
    reference = modal_form(model, task.command_names, sim.output_names(task), record).gust_response[100:]
    seen = np.abs(reference).max(axis=0) > 0                            # (the flap sees no gust)
    peak = np.abs(reference[:, seen]).max(axis=0)
    np.testing.assert_allclose(sim._gust_response[0][:, seen] / peak, reference[:, seen] / peak, rtol=0, atol=1e-10)
    late = np.abs(reference[-50:, seen]).max(axis=0)
    assert np.all(late < 0.7 * np.abs(reference[:50, seen]).max(axis=0))  # it decays once the episode starts


def test_episode_gust_response_is_the_cores_response_to_that_gust(model, task):
    """The convolution with the gust path's impulse response equals the modal recursion that builds the plant's
    chirp response (pipeline.sim.plant.modal_form) for a drawn 1-cos train and harmonic segments."""
    sim = BatchedGLASimulator([training_plant(model, task)], task, 6, gust_mix=MIXED, seed=1)
    sim.reset()
    seen = set()
    for i, episode in enumerate(sim.episode_gusts):
        if episode.preroll is not None:
            continue
        seen.add(episode.kind)
        reference = modal_form(model, task.command_names, sim.output_names(task),
                               episode.angle(task.gust)).gust_response
        peak = np.maximum(np.abs(reference).max(axis=0), 1e-300)
        np.testing.assert_allclose(sim._gust_response[i] / peak, reference / peak, rtol=0, atol=1e-10)
    assert len(seen) >= 2


def test_one_minus_cos_episodes_follow_the_airspeed_of_the_copys_plant(model, task):
    """With airspeed randomisation the 1-cos gust lasts 2 H / U of the copy's own plant."""
    import dataclasses

    faster = dataclasses.replace(model, airspeed=50.0)
    mix = GustMix(one_minus_cos=OneMinusCosMix(1.0, (2.0, 2.0), (0.1, 0.1), 0.3))
    sim = BatchedGLASimulator([training_plant(model, task), training_plant(faster, task)], task, 8, gust_mix=mix)
    sim.reset()
    assert len(set(sim.plant_index.tolist())) == 2
    for i, episode in enumerate(sim.episode_gusts):
        duration_steps = np.count_nonzero(episode.gust)
        speed = sim.plants[sim.plant_index[i]].airspeed
        assert duration_steps == pytest.approx(2 * 2.0 / speed / task.dt, abs=1)


@pytest.mark.parametrize("override, key", [
    ("train.gust_mix.calm_probability=1.5", "train.gust_mix.calm_probability"),
    ("train.gust_mix.one_minus_cos.probability=-0.1", "train.gust_mix.one_minus_cos.probability"),
    ("train.gust_mix.chirp_amplitude_scale=[2.0,1.0]", "train.gust_mix.chirp_amplitude_scale"),
    ("train.gust_mix.chirp_amplitude_scale=[-1.0,1.0]", "train.gust_mix.chirp_amplitude_scale"),
    ("train.gust_mix.one_minus_cos.gradient_m=[2.5,0.5]", "train.gust_mix.one_minus_cos.gradient_m"),
    ("train.gust_mix.one_minus_cos.gradient_m=[0.0,0.5]", "train.gust_mix.one_minus_cos.gradient_m"),
    ("train.gust_mix.one_minus_cos.interval_s=0", "train.gust_mix.one_minus_cos.interval_s"),
    ("train.gust_mix.harmonic.frequency_hz=[5.0]", "train.gust_mix.harmonic.frequency_hz"),
    ("train.gust_mix.harmonic.amplitude_deg=[0.1,-0.2]", "train.gust_mix.harmonic.amplitude_deg"),
    ("train.gust_mix.harmonic.segment_s=0", "train.gust_mix.harmonic.segment_s"),
    ("train.gust_mix.initial_state.preroll_s=0", "train.gust_mix.initial_state.preroll_s"),
    ("train.gust_mix.initial_state.gust_std_deg=-1", "train.gust_mix.initial_state.gust_std_deg"),
    ("train.gust_mix.harmonic.probability=0.6 train.gust_mix.calm_probability=0.6", "train.gust_mix.calm_probability"),
    ("train.gust_mix.calm_probability=yes", "train.gust_mix.calm_probability"),
])
def test_bad_gust_mix_values_name_their_key(override, key):
    with pytest.raises(ConfigError) as excinfo:
        compose_config(SHORT + override.split())
    assert key in str(excinfo.value)


@pytest.mark.parametrize("overrides, key", [
    (["train.gust_mix.harmonic.probability=0.5", "train.gust_mix.harmonic.frequency_hz=[5.0,600.0]"],
     "train.gust_mix.harmonic.frequency_hz"),                                   # above Nyquist (dt = 1 ms)
    (["train.gust_mix.one_minus_cos.probability=0.5", "train.gust_mix.one_minus_cos.amplitude_deg=[0.0,0.0]"],
     "train.gust_mix.one_minus_cos.amplitude_deg"),                             # a 1-cos episode would be calm
    (["train.gust_mix.harmonic.probability=0.5", "train.gust_mix.harmonic.amplitude_deg=[0.0,0.0]"],
     "train.gust_mix.harmonic.amplitude_deg"),
    (["train.gust_mix.initial_state.probability=0.5", "train.gust_mix.initial_state.gust_std_deg=0.0"],
     "train.gust_mix.initial_state.gust_std_deg"),                              # the state would be rest
])
def test_a_mix_option_without_effect_is_a_config_error_naming_its_key(model, overrides, key):
    cfg = compose_config(SHORT + overrides)
    with pytest.raises(ConfigError) as excinfo:
        gust_mix_from_config(group(cfg.train, TrainConfig, "train").gust_mix, model.dt)
    assert key in str(excinfo.value)


TINY = ["train=sac_paper", "gust.chirp.sweep_s=0.4", "gust.chirp.duration_s=0.5", "gust.chirp.f0_hz=5.0",
        "gust.chirp.f1_hz=12.0", "train.sac.episodes=4", "train.schedule.n_envs=4", "train.sac.learning_starts=200",
        "train.sac.batch_size=32", "train.checkpoints=0", "train.progress_every_s=1000", "flow.envelope_airspeeds_ms=[30.0,40.0,50.0]"]


@pytest.mark.parametrize("backend", ["sb3", "fast"])
def test_both_backends_train_on_the_mixed_gusts(monkeypatch, backend):
    """train.backend sb3 (GLAVecEnv) and fast (one simulator for the ensemble) step the same simulator with the
    configured mix: every episode of every copy drew its gust from it."""
    from pipeline.control.training import train_policies

    drawn = []
    original = BatchedGLASimulator._draw_gusts

    def recording(self, copies):
        original(self, copies)
        drawn.extend((self.gust_mix, self.episode_gusts[i].kind) for i in np.atleast_1d(copies))

    monkeypatch.setattr(BatchedGLASimulator, "_draw_gusts", recording)
    cfg = compose_config(TINY + [f"train.backend={backend}", "train.gust_mix.calm_probability=0.5",
                                 "train.gust_mix.harmonic.probability=0.5"])
    runs = train_policies(training_settings(cfg), [toy_ase_model()], "flap4", [0, 1])
    assert len(runs) == 2
    kinds = [kind for _, kind in drawn]
    # per seed 4 copies at the reset and 4 more episodes (4 episodes of budget over staggered copies)
    assert len(kinds) >= 2 * (4 + 3) and set(kinds) == {"calm", "harmonic"}
    assert all(mix.calm_probability == 0.5 and mix.harmonic.probability == 0.5 for mix, _ in drawn)
