"""The fast SAC learner (pipeline/control/fast_sac.py) against SB3's SAC: same losses, gradients and updated
state on the same batch, noise and parameters; state transfer; acting."""

from functools import lru_cache

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from pipeline.config import compose_config, training_settings
from pipeline.control.env import GLAVecEnv, training_plant
from pipeline.control.fast_sac import SACEnsemble
from pipeline.control.task import task_for
from pipeline.control.training import build_agent, schedule_from_config
from pipeline.model.toy import toy_ase_model

RTOL = 1e-5


@lru_cache(maxsize=None)
def _config(overrides: tuple):
    return compose_config(["train=sac_paper", "train.schedule.n_envs=2", "train.sac.batch_size=64", *overrides])


def _agent(actuator_set="flap4", seed=0, overrides=()):
    model = toy_ase_model()
    cfg = _config(tuple(overrides))
    task = task_for(training_settings(cfg), model.dt, actuator_set)
    env = GLAVecEnv([training_plant(model, task)], task, 2)
    agent = build_agent(cfg.train, env, schedule_from_config(cfg.train), seed=seed)
    agent.set_logger(Logger(folder=None, output_formats=[]))
    return agent


def _batch(agent, rng):
    """A replay batch with observations of the size the GLA task produces and actions inside (-1, 1)."""
    B, n_o, n_a = agent.batch_size, agent.observation_space.shape[0], agent.action_space.shape[0]
    f = lambda *shape: th.as_tensor(rng.standard_normal(shape).astype(np.float32))  # noqa: E731
    actions = th.as_tensor(rng.uniform(-0.99, 0.99, (B, n_a)).astype(np.float32))
    rewards = th.as_tensor(rng.uniform(0, 1, (B, 1)).astype(np.float32))
    return ReplayBufferSamples(f(B, n_o), actions, f(B, n_o), th.zeros(B, 1), rewards)


class _Recorder:
    """Wraps an optimiser's step to keep a copy of the gradients it applies."""

    def __init__(self, optimizer):
        self.grads = None
        step = optimizer.step

        def recording_step(*args, **kwargs):
            self.grads = [p.grad.detach().clone() for group in optimizer.param_groups for p in group["params"]]
            return step(*args, **kwargs)

        optimizer.step = recording_step


def _sb3_update(agent, batch, seed):
    """One SB3 update on ``batch`` with the torch RNG at ``seed``; returns losses and applied gradients."""
    agent.replay_buffer.sample = lambda *args, **kwargs: batch
    recorders = {name: _Recorder(opt) for name, opt in (("actor", agent.actor.optimizer),
                                                          ("critic", agent.critic.optimizer),
                                                          ("ent", agent.ent_coef_optimizer))}
    th.manual_seed(seed)
    agent.train(gradient_steps=1, batch_size=agent.batch_size)
    logged = agent.logger.name_to_value
    losses = {"critic": logged["train/critic_loss"], "actor": logged["train/actor_loss"],
              "ent_coef": logged["train/ent_coef"], "ent_coef_loss": logged["train/ent_coef_loss"]}
    return losses, {name: r.grads for name, r in recorders.items()}


def _noise(seed, B, n_a):
    """The standard-normal draws SB3's two ``action_log_prob`` calls make after ``th.manual_seed(seed)``."""
    th.manual_seed(seed)
    first = th.empty(B, n_a).normal_()
    return first, th.empty(B, n_a).normal_()


def _rel(a, b):
    a, b = th.as_tensor(a, dtype=th.float64), th.as_tensor(b, dtype=th.float64)
    return float((a - b).norm() / max(float(b.norm()), 1e-30))


def _sb3_grads_in_fast_layout(ensemble, agent, grads):
    """SB3's per-parameter gradients (in its optimisers' parameter order), written into buffers of the
    ensemble's layout (agent 0)."""
    actor_g, critic_g = np.zeros_like(ensemble.actor), np.zeros_like(ensemble.critic)
    for optimizer, g, pairs in (
            (agent.actor.optimizer, grads["actor"],
             list(zip(ensemble.actor_linears(agent.actor), ensemble.actor_views(0, actor_g)))),
            (agent.critic.optimizer, grads["critic"],
             [p for c, q in enumerate(agent.critic.q_networks)
              for p in zip(ensemble.critic_linears(q), ensemble.critic_views(0, c, critic_g))])):
        by_param = {id(p): gp for group in optimizer.param_groups for p, gp in zip(group["params"], g)}
        assert len(by_param) == 2 * len(pairs)
        for lin, (W, b) in pairs:
            W[:] = by_param[id(lin.weight)].numpy().T
            b[:] = by_param[id(lin.bias)].numpy()
    return actor_g, critic_g


@pytest.mark.parametrize("actuator_set, odd", [("flap4", True), ("flap4", False), ("flaps34", True)])
def test_update_matches_sb3(actuator_set, odd):
    """Losses, gradients and the updated state of one update agree with SB3's to <= 1e-5 (relative), after
    a few SB3 updates so that Adam's moments and the targets are not at their initial values."""
    agent = _agent(actuator_set, overrides=[f"train.sac.odd_actor={str(odd).lower()}"])
    rng = np.random.default_rng(1)
    for i in range(3):
        _sb3_update(agent, _batch(agent, rng), seed=100 + i)
    ensemble = SACEnsemble.from_sb3([agent])
    batch = _batch(agent, rng)
    losses, grads = _sb3_update(agent, batch, seed=7)
    e1, e2 = _noise(7, agent.batch_size, agent.action_space.shape[0])
    fast = ensemble.update_on(batch.observations[None], batch.actions[None], batch.rewards[:, 0][None],
                              batch.next_observations[None], e1[None], e2[None])

    for name in ("critic", "actor", "ent_coef", "ent_coef_loss"):
        assert float(getattr(fast, name)[0]) == pytest.approx(losses[name], rel=RTOL, abs=1e-7), name
    actor_g, critic_g = _sb3_grads_in_fast_layout(ensemble, agent, grads)
    assert _rel(ensemble.actor_grad, actor_g) <= RTOL
    assert _rel(ensemble.critic_grad, critic_g) <= RTOL
    assert float(ensemble.log_ent_grad[0]) == pytest.approx(float(grads["ent"][0][0]), rel=RTOL)

    # The state after the update: weights, targets, temperature and Adam moments, back in SB3 form.
    reference = {k: v.clone() for k, v in agent.policy.state_dict().items()}
    ensemble.to_sb3([agent])
    # The odd actor's output bias cancels in (g(o) - g(-o)) / 2: its gradient is round-off in both learners,
    # and Adam turns round-off into steps of up to ~lr. Everything else must agree.
    output_bias = f"actor.mu.{len(agent.actor.mu) - 1}.bias"
    for key, value in agent.policy.state_dict().items():
        if odd and key == output_bias:
            assert float((value - reference[key]).abs().max()) <= 3 * agent.learning_rate
        else:
            assert _rel(value, reference[key]) <= RTOL, key
    assert agent.actor.optimizer.state_dict()["state"][0]["step"] == 4


@pytest.mark.parametrize("odd, squared, temporal, spatial", [(True, True, 2.0, 2.0), (False, True, 0.0, 3.0),
                                                            (True, False, 1.0, 0.5)])
def test_update_with_smoothness_terms_matches_sb3(odd, squared, temporal, spatial):
    """With the CAPS terms (pipeline/control/smoothness.py, attached to SB3's actor step) the fast update's
    actor gradient and smoothness loss agree with SB3's to <= 1e-5 on the same batch, noise and perturbation."""
    from pipeline.control.smoothness import SmoothnessWeights, attach_to_sb3_actor, smoothness_loss

    agent = _agent("flap4", overrides=[f"train.sac.odd_actor={str(odd).lower()}"])
    rng = np.random.default_rng(3)
    for i in range(3):
        _sb3_update(agent, _batch(agent, rng), seed=200 + i)
    weights = SmoothnessWeights(temporal=temporal, spatial=spatial, spatial_std=0.1, squared=squared)
    batch = _batch(agent, rng)
    agent.replay_buffer.sample = lambda *args, **kwargs: batch
    recorders = {name: _Recorder(opt) for name, opt in (("actor", agent.actor.optimizer),
                                                          ("critic", agent.critic.optimizer))}
    plain = SACEnsemble.from_sb3([agent])        # the same state without the terms
    attach_to_sb3_actor(agent, weights)          # wraps the recorder: its gradient includes the CAPS terms
    ensemble = SACEnsemble.from_sb3([agent])
    assert ensemble.settings.smoothness == weights
    B, n_o, n_a = agent.batch_size, agent.observation_space.shape[0], agent.action_space.shape[0]
    th.manual_seed(11)
    e1, e2 = th.empty(B, n_a).normal_(), th.empty(B, n_a).normal_()
    perturbation = th.randn_like(batch.observations)     # SB3's third draw: the spatial term's
    with th.no_grad():
        expected_smoothness = float(smoothness_loss(lambda o: agent.actor(o, deterministic=True),
                                                    batch.observations, batch.next_observations, weights,
                                                    perturbation))
    th.manual_seed(11)
    agent.train(gradient_steps=1, batch_size=B)
    fast = ensemble.update_on(batch.observations[None], batch.actions[None], batch.rewards[:, 0][None],
                              batch.next_observations[None], e1[None], e2[None], perturbation[None])
    assert float(fast.smoothness[0]) == pytest.approx(agent.smoothness_last, rel=RTOL)
    assert float(fast.smoothness[0]) == pytest.approx(expected_smoothness, rel=RTOL)
    assert float(fast.actor[0]) == pytest.approx(agent.logger.name_to_value["train/actor_loss"], rel=RTOL)
    actor_g, critic_g = _sb3_grads_in_fast_layout(ensemble, agent, {n: r.grads for n, r in recorders.items()})
    assert _rel(ensemble.actor_grad, actor_g) <= RTOL
    assert _rel(ensemble.critic_grad, critic_g) <= RTOL
    # the terms matter in this comparison: without them the actor gradient is far from SB3's
    plain.update_on(batch.observations[None], batch.actions[None], batch.rewards[:, 0][None],
                    batch.next_observations[None], e1[None], e2[None])
    assert not plain.settings.smoothness.active and _rel(plain.actor_grad, actor_g) > 100 * RTOL


def test_n_step_update_matches_sb3_with_per_row_discounts():
    """n-step rows (SB3's ``NStepReplayBuffer`` samples: ``discounts`` gamma^k, k <= n where a window stopped at
    an episode's end) give SB3's losses and gradients, and a row's discount is what bootstraps it."""
    agent = _agent("flap4", overrides=["train.sac.n_step_returns=3"])
    assert SACEnsemble.from_sb3([agent]).settings.n_steps == 3
    rng = np.random.default_rng(5)
    for i in range(3):
        _sb3_update(agent, _batch(agent, rng), seed=300 + i)
    ensemble = SACEnsemble.from_sb3([agent])
    one_step = SACEnsemble.from_sb3([agent])
    batch = _batch(agent, rng)
    gamma = agent.gamma
    discounts = th.as_tensor(gamma ** rng.integers(1, 4, size=(agent.batch_size, 1)), dtype=th.float32)
    batch = batch._replace(discounts=discounts)
    losses, grads = _sb3_update(agent, batch, seed=9)
    e1, e2 = _noise(9, agent.batch_size, agent.action_space.shape[0])
    args = (batch.observations[None], batch.actions[None], batch.rewards[:, 0][None], batch.next_observations[None],
            e1[None], e2[None])
    fast = ensemble.update_on(*args, discounts=discounts[:, 0][None])
    for name in ("critic", "actor", "ent_coef", "ent_coef_loss"):
        assert float(getattr(fast, name)[0]) == pytest.approx(losses[name], rel=RTOL, abs=1e-7), name
    _, critic_g = _sb3_grads_in_fast_layout(ensemble, agent, grads)
    assert _rel(ensemble.critic_grad, critic_g) <= RTOL
    # a row's discount is what bootstraps it: with 0 the target is the reward alone, so the critic loss is
    # 0.5 sum_c mean_b (Q_c(o, a) - r)^2 of the critics before the update
    q = one_step.q_values(batch.observations[None].numpy(), batch.actions[None].numpy())[0]
    expected = 0.5 * sum(np.mean((q[c].astype(np.float64) - batch.rewards[:, 0].numpy()) ** 2) for c in range(len(q)))
    terminal = one_step.update_on(*args, discounts=np.zeros((1, agent.batch_size), np.float32))
    assert float(terminal.critic[0]) == pytest.approx(expected, rel=RTOL)


def test_n_step_returns_sum_the_window_and_stop_at_an_episode_end():
    """Each window's return, next observation and bootstrap factor against a direct sum: 2 x 3 copies, n = 3,
    episodes of different lengths (ends at different steps per copy)."""
    from pipeline.control.fast_sac import NStepReturns

    rng = np.random.default_rng(0)
    K, N, n_o, n_a, n, gamma, T = 2, 3, 2, 1, 3, 0.9, 12
    obs = rng.standard_normal((T, K, N, n_o)).astype(np.float32)
    act = rng.uniform(-1, 1, (T, K, N, n_a)).astype(np.float32)
    rew = rng.uniform(-1, 0, (T, K, N))
    nxt = rng.standard_normal((T, K, N, n_o)).astype(np.float32)
    done = np.zeros((T, K, N), bool)
    done[4, 0, 1] = done[5, 1, 2] = done[9, 0, 1] = done[6, 0, 0] = True
    windows = NStepReturns(n, gamma, (K, N), n_o, n_a)
    for t in range(T):
        out = windows.push(obs[t], act[t], rew[t], nxt[t], done[t])
        if t < n - 1:
            assert out is None
            continue
        o, a, R, next_obs, disc = out
        start = t - n + 1
        np.testing.assert_array_equal(o, obs[start])
        np.testing.assert_array_equal(a, act[start])
        for k in range(K):
            for c in range(N):
                total, steps = 0.0, 0
                for i in range(n):
                    total += gamma ** i * rew[start + i, k, c]
                    steps = i + 1
                    if done[start + i, k, c]:
                        break
                assert R[k, c] == pytest.approx(total, rel=1e-6)
                assert disc[k, c] == pytest.approx(gamma ** steps, rel=1e-6)
                np.testing.assert_array_equal(next_obs[k, c], nxt[start + steps - 1, k, c])


def test_one_step_buffer_refuses_discounts_and_n_step_buffer_needs_them():
    from pipeline.control.fast_sac import ReplayBuffer

    z = np.zeros((1, 2, 3), np.float32)
    with pytest.raises(ValueError, match="discounts"):
        ReplayBuffer(1, 4, 2, 3, 1).add(z, z[..., :1], z[..., 0], z, np.ones((1, 2), np.float32))
    with pytest.raises(ValueError, match="discounts"):
        ReplayBuffer(1, 4, 2, 3, 1, discounts=True).add(z, z[..., :1], z[..., 0], z)


def test_smoothness_update_without_perturbation_is_refused():
    from pipeline.control.smoothness import SmoothnessWeights

    agent = _agent()
    agent.smoothness_weights = SmoothnessWeights(spatial=1.0)
    ensemble = SACEnsemble.from_sb3([agent])
    rng = np.random.default_rng(0)
    B, n_o = 64, agent.observation_space.shape[0]
    data = rng.standard_normal((1, B, 2 * n_o + 2)).astype(np.float32)
    with pytest.raises(ValueError, match="perturbation"):
        ensemble.update(data, np.arange(B)[None], np.zeros((1, 2, B, 1), np.float32))


def test_state_transfer_round_trip_is_exact():
    agents = [_agent(seed=s) for s in (0, 1)]
    rng = np.random.default_rng(0)
    for agent in agents:
        _sb3_update(agent, _batch(agent, rng), seed=3)
    ensemble = SACEnsemble.from_sb3(agents)
    fresh = [_agent(seed=5) for _ in agents]
    ensemble.to_sb3(fresh)
    for agent, copy in zip(agents, fresh):
        for (key, a), b in zip(agent.policy.state_dict().items(), copy.policy.state_dict().values()):
            assert th.equal(a, b), key
        for opt, opt_copy in ((agent.actor.optimizer, copy.actor.optimizer),
                              (agent.critic.optimizer, copy.critic.optimizer),
                              (agent.ent_coef_optimizer, copy.ent_coef_optimizer)):
            for s, s_copy in zip(opt.state_dict()["state"].values(), opt_copy.state_dict()["state"].values()):
                assert all(th.equal(s[k], s_copy[k]) for k in ("step", "exp_avg", "exp_avg_sq"))
        assert th.equal(agent.log_ent_coef, copy.log_ent_coef)


def test_ensemble_update_equals_separate_updates():
    """K agents updated together give exactly what each gives alone: the ensemble computes every agent
    separately, in the same order (so a seed's training does not depend on the ensemble it is part of)."""
    agents = [_agent(seed=s) for s in (0, 1, 2)]
    together = SACEnsemble.from_sb3(agents)
    alone = [SACEnsemble.from_sb3([a]) for a in agents]
    rng = np.random.default_rng(4)
    B, n_o, n_a = 64, agents[0].observation_space.shape[0], 1
    for _ in range(3):
        obs, next_obs = (rng.standard_normal((3, B, n_o)).astype(np.float32) for _ in range(2))
        act = rng.uniform(-1, 1, (3, B, n_a)).astype(np.float32)
        rew = rng.uniform(0, 1, (3, B)).astype(np.float32)
        e1, e2 = (rng.standard_normal((3, B, n_a)).astype(np.float32) for _ in range(2))
        together.update_on(obs, act, rew, next_obs, e1, e2)
        for k, one in enumerate(alone):
            one.update_on(obs[k:k + 1], act[k:k + 1], rew[k:k + 1], next_obs[k:k + 1], e1[k:k + 1], e2[k:k + 1])
    for name in ("actor", "critic", "target", "log_ent", "actor_m", "critic_v", "ent_v"):
        assert np.array_equal(getattr(together, name), np.concatenate([getattr(one, name) for one in alone])), name


def test_numpy_acting_matches_sb3_actor():
    agent = _agent("flaps34", overrides=["train.sac.odd_actor=true"])
    ensemble = SACEnsemble.from_sb3([agent])
    rng = np.random.default_rng(2)
    obs = rng.standard_normal((1, 16, agent.observation_space.shape[0])).astype(np.float32)
    with th.no_grad():
        deterministic = agent.actor(th.as_tensor(obs[0]), deterministic=True).numpy()
        mean, log_std, _ = agent.actor.get_action_dist_params(th.as_tensor(obs[0]))
    np.testing.assert_allclose(ensemble.act(obs)[0], deterministic, rtol=1e-5, atol=1e-6)
    noise = rng.standard_normal((1, 16, 2)).astype(np.float32)
    expected = np.tanh(mean.numpy() + np.exp(log_std.numpy()) * noise[0])
    np.testing.assert_allclose(ensemble.act(obs, noise)[0], expected, rtol=1e-5, atol=1e-6)


SHORT_TRAINING = ["train=sac_paper", "gust.chirp.sweep_s=0.8", "gust.chirp.duration_s=1.0", "gust.chirp.f0_hz=5.0",
                  "gust.chirp.f1_hz=12.0", "train.sac.episodes=20", "train.schedule.n_envs=4",
                  "train.sac.learning_starts=500", "train.sac.batch_size=64", "train.checkpoints=1",
                  "train.progress_every_s=1000", "train.sac.learning_rate=1e-3",
                  "train.sac.ent_coef_learning_rate=1e-3", "train.policy_selection=final"]


@pytest.mark.slow
def test_short_training_of_both_backends_reaches_the_same_reduction():
    """Five seeds per backend, 20 one-second episodes on the toy wing (~1000 updates each): the WRBM
    reduction at 8.6 Hz of both is high, and the two sets of seeds are not separated (measured: fast 89.7-93.9 %,
    sb3 90.7-93.6 %). SB3 takes ~55 s of CPU here, the fast backend ~3 s."""
    from pipeline.control.evaluation import training_metrics
    from pipeline.control.export import numpy_actor_from_sb3
    from pipeline.control.training import train_policies

    model = toy_ase_model()
    reductions = {}
    for backend in ("sb3", "fast"):
        cfg = compose_config(SHORT_TRAINING + [f"train.backend={backend}"])
        runs = train_policies(training_settings(cfg), [model], "flap4", [0, 1, 2, 3, 4], stream=open("/dev/null", "w"))
        values = []
        for run in runs:
            t = run.task
            actor = numpy_actor_from_sb3(run.model, t.observation_scale, t.max_deflection, t.observation_names,
                                         t.command_names, t.dt)
            values.append(training_metrics(model, actor, cfg.gust)[0]["wrbm_reduction_pct_8p6hz"])
        reductions[backend] = np.array(values)
    sb3, fast = reductions["sb3"], reductions["fast"]
    assert np.median(sb3) > 80 and np.median(fast) > 80, reductions
    assert not (fast.max() < sb3.min() or sb3.max() < fast.min()), reductions   # not separated
    spread = max(sb3.max(), fast.max()) - min(sb3.min(), fast.min())
    assert abs(np.median(fast) - np.median(sb3)) <= spread / 2, reductions


def test_switching_the_update_threads_between_rounds_changes_no_bit():
    """``train_ensemble`` asks ``update_threads`` before every learning round (the training gives the updates the
    second core while the gate worker waits): three agents trained with numba's threads switched between 1 and
    2 from round to round end with the parameters and optimiser moments of a fixed single thread,
    bit for bit, the count is asked once per round, and the caller's count holds again at the end."""
    import numba

    from pipeline.control.fast_sac import LoopSchedule, train_ensemble
    from pipeline.control.simulator import BatchedGLASimulator

    model = toy_ase_model()
    cfg = _config(())
    task = task_for(training_settings(cfg), model.dt, "flap4")
    before = numba.get_num_threads()
    asked = []

    def alternating():
        asked.append(len(asked) % 2 + 1)
        return min(asked[-1], numba.config.NUMBA_NUM_THREADS)

    def trained(update_threads):
        agents = [_agent(seed=s) for s in (0, 1, 2)]
        learner = SACEnsemble.from_sb3(agents)
        env = BatchedGLASimulator([training_plant(model, task)], task, 3 * 2, seed=7)
        loop = LoopSchedule(total_steps=400, n_copies=2, train_freq=4, gradient_steps=2, learning_starts=100,
                            buffer_size=1000)
        numba.set_num_threads(1)
        try:
            train_ensemble(learner, env, loop, [np.random.default_rng(s) for s in (0, 1, 2)],
                           update_threads=update_threads)
            assert numba.get_num_threads() == 1          # the caller's count again after the last round
        finally:
            numba.set_num_threads(before)
        return learner

    fixed, switched = trained(None), trained(alternating)
    rounds = (400 - 100) // (2 * 4)          # learning rounds once the first 100 transitions per agent are in
    assert rounds - 1 <= len(asked) <= rounds + 1 and {1, 2} <= set(asked)
    for name in ("actor", "critic", "target", "log_ent", "actor_m", "critic_v", "ent_v"):
        assert np.array_equal(getattr(fixed, name), getattr(switched, name)), name
