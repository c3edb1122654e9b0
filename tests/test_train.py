"""A short training run: MLflow logging to a temporary store, export, metrics, and seed determinism."""

import json

import numpy as np
import pytest
import torch as th

from pipeline.config import compose_config, training_settings
from pipeline.sim.controllers import load_controller
from pipeline.control.training import train_policies, train_policy
from pipeline.io.errors import ConfigError
from pipeline.model.toy import toy_ase_model

TINY = ["train=sac_paper", "gust.chirp.sweep_s=0.4", "gust.chirp.duration_s=0.5", "gust.chirp.f0_hz=5.0", "gust.chirp.f1_hz=12.0",
        "train.sac.episodes=8", "train.schedule.n_envs=4", "train.sac.learning_starts=200",
        "train.sac.batch_size=32", "train.checkpoints=2", "train.progress_every_s=1000", "flow.envelope_airspeeds_ms=[30.0,40.0,50.0]"]


def test_short_training_logs_to_mlflow_and_exports(tmp_path, monkeypatch):
    import mlflow

    from pipeline.control.train import run_stage

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    # The SB3 backend through the stage (the fast one: test_fast_backend_stage_logs_and_exports_the_same_bytes_twice)
    # paths.models: an empty folder, so the checkpoints are checked on the toy model only, not on whatever models
    # a pipeline run left in data/models (another profile's, in CI's folder)
    cfg = compose_config(TINY + ["train.backend=sb3", f"paths.policies={tmp_path / 'policies'}",
                                 f"paths.models={tmp_path / 'models'}",
                                 f"paths.metrics={tmp_path / 'metrics'}",
                                 f"paths.plots={tmp_path / 'plots'}",
                                 f"train.mlflow_artifacts={tmp_path / 'artifacts'}"])
    metrics = run_stage(cfg, "flap4", [toy_ase_model()], params_file=None)

    policy = tmp_path / "policies" / "flap4"
    for name in ("sac_model.zip", "actor.onnx", "actor_numpy.npz", "training_history.json", "c/gla_flap4.h",
                 "c/gla_flap4.c"):
        assert (policy / name).exists(), name
    written = json.loads((tmp_path / "metrics" / "summaries" / "train_flap4.json").read_text())
    assert written["wrbm_reduction_pct_8p6hz"] == pytest.approx(metrics["wrbm_reduction_pct_8p6hz"])
    for key in ("wrbm_reduction_pct_8p6hz", "chirp_max_attenuation_db", "chirp_max_attenuation_hz",
                "env_steps", "gradient_updates", "episodes"):
        assert key in written
    assert not [key for key in written if "wall" in key]                 # wall times are not results
    timings = json.loads((tmp_path / "metrics" / "timings" / "train_flap4.json").read_text())
    assert 0 < timings["train_wall_s"] <= timings["stage_wall_s"] and timings["stage"] == "train@flap4"
    assert 0 < timings["checkpoint_gates_wall_s"] < timings["train_wall_s"]      # the checkpoints' verification
    assert timings["learning_wall_s"] == pytest.approx(timings["train_wall_s"] - timings["checkpoint_gates_wall_s"],
                                                       abs=2e-3)
    # the stage's other parts, inside its wall time beside the training; numba's compilation of this process
    parts = timings["parts_s"]
    assert set(parts) == {"evaluation_s", "export_s", "figures_s", "mlflow_s"} and min(parts.values()) > 0
    assert timings["train_wall_s"] + sum(parts.values()) < timings["stage_wall_s"]
    assert timings["compile_s"] >= 0 and timings["gate_worker_compile_s"] >= 0
    assert written["env_steps"] == 8 * 500
    assert written["episodes"] == pytest.approx(8.0)
    assert written["gradient_updates"] > 0
    for name in ("training_statistics.png", "state_trajectories.png", "wrbm_attenuation.png"):
        assert (tmp_path / "plots" / "train" / "flap4" / name).stat().st_size > 0
    assert load_controller(policy / "actor_numpy.npz").command_names == ("flap4_cmd",)

    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    runs = mlflow.search_runs(experiment_names=[str(cfg.mlflow.experiment)], output_format="list")
    assert len(runs) == 1
    run = runs[0]
    assert run.data.params["train.sac.gamma"] == "0.9999"
    assert run.info.status == "FINISHED" and run.data.tags["gla.pid"].isdigit()
    assert run.data.metrics["train_wall_s"] == pytest.approx(timings["train_wall_s"], abs=1e-3)
    # one seed: one run, no child runs; the selection rule and the exported seed are tagged
    assert run.data.tags["policy_selection"] == "last_stable" and run.data.tags["exported_seed"] == "0"
    assert "seeds.wrbm_reduction_pct_8p6hz.median" in run.data.metrics
    client = mlflow.MlflowClient()
    episode_rewards = client.get_metric_history(run.info.run_id, "episode_reward")
    assert len(episode_rewards) >= 1
    assert {"episode_q0", "episode_wrbm_p2p", "episode_acc_5a_p2p", "episode_reward_moving_average"} \
        <= set(run.data.metrics)
    assert any(key.startswith("train_") for key in run.data.metrics)  # SB3 losses through the KVWriter
    artifacts = {a.path for folder in ("policy", "figures") for a in client.list_artifacts(run.info.run_id, folder)}
    assert {"policy/actor.onnx", "policy/actor_numpy.npz", "policy/sac_model.zip",
            "figures/training_statistics.png"} <= artifacts
    assert run.info.run_name == "train flap4 seed0"
    assert run.data.tags["stage"] == "train" and run.data.tags["actuator_set"] == "flap4"
    assert run.data.tags["seed"] == "0" and len(run.data.tags["config_hash"]) == 12
    # One step axis, environment steps, for every curve; SB3's losses often enough to plot.
    steps = {key: [m.step for m in client.get_metric_history(run.info.run_id, key)]
             for key in ("episode_reward", "checkpoint_wrbm_p2p", "train_actor_loss")}
    assert all(0 < s <= 8 * 500 for v in steps.values() for s in v)
    assert steps["checkpoint_wrbm_p2p"][-1] == 8 * 500
    assert len(steps["train_actor_loss"]) >= 10
    # The policy as a registered MLflow model that predicts what the exported actor does.
    actor = load_controller(policy / "actor_numpy.npz")
    (version,) = mlflow.MlflowClient().search_model_versions("name = 'gla-flap4'")
    assert version.run_id == run.info.run_id
    obs = np.random.default_rng(0).standard_normal((50, len(actor.observation_names))) * actor.observation_scale
    import pandas as pd
    got = mlflow.pyfunc.load_model("models:/gla-flap4/latest").predict(
        pd.DataFrame(obs, columns=list(actor.observation_names)))
    np.testing.assert_allclose(got.to_numpy(), actor(obs), atol=1e-6, rtol=0)


def _actor_weights(cfg):
    run = train_policy(training_settings(cfg), [toy_ase_model()], "flap4", stream=open("/dev/null", "w"))
    return [p.detach().clone() for p in run.model.actor.parameters()] + \
           [p.detach().clone() for p in run.model.critic.parameters()]


@pytest.mark.parametrize("backend", ["sb3", "fast"])
def test_same_config_and_seed_give_the_same_weights(backend):
    short = TINY + ["train.sac.episodes=4", "train.checkpoints=0", f"train.backend={backend}"]
    cfg = compose_config(short)
    first, second = _actor_weights(cfg), _actor_weights(cfg)
    assert all(th.equal(a, b) for a, b in zip(first, second))
    other = _actor_weights(compose_config(short + ["seed=1"]))
    assert not all(th.equal(a, b) for a, b in zip(first, other))


def test_fast_backend_stage_logs_and_exports_the_same_bytes_twice(tmp_path, monkeypatch):
    """train.backend=fast through the stage: SB3's loss keys reach MLflow, the exports load, and the same
    config and seed give byte-identical policy files."""
    import mlflow

    from pipeline.control.train import run_stage

    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    files = {}
    for name in ("a", "b"):
        out = tmp_path / name
        cfg = compose_config(TINY + ["train.backend=fast", f"paths.policies={out / 'policies'}",
                                     f"paths.models={tmp_path / 'models'}",
                                     f"paths.metrics={out / 'metrics'}", f"paths.plots={out / 'plots'}",
                                     f"train.mlflow_artifacts={tmp_path / 'artifacts'}"])
        metrics = run_stage(cfg, "flap4", [toy_ase_model()], params_file=None)
        assert metrics["env_steps"] == 8 * 500 and metrics["gradient_updates"] > 0
        policy = out / "policies" / "flap4"
        files[name] = {str(f.relative_to(policy)): f.read_bytes() for f in sorted(policy.rglob("*")) if f.is_file()}
    assert {"sac_model.zip", "actor.onnx", "actor_numpy.npz", "training_history.json"} <= set(files["a"])
    assert files["a"] == files["b"]
    assert load_controller(tmp_path / "a" / "policies" / "flap4" / "actor_numpy.npz").command_names == \
        ("flap4_cmd",)
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'mlflow.db'}")
    run = mlflow.search_runs(experiment_names=[str(cfg.mlflow.experiment)], output_format="list")[0]
    assert {"train_actor_loss", "train_critic_loss", "train_ent_coef", "train_ent_coef_loss",
            "episode_reward", "episode_q0"} <= set(run.data.metrics)


def test_fast_backend_trains_several_seeds_together_and_saves_a_loadable_sb3_model(tmp_path):
    from pipeline.control.export import save_sb3_model
    from pipeline.control.training import GLASAC, train_policies

    cfg = compose_config(TINY + ["train.backend=fast", "train.checkpoints=1"])
    runs = train_policies(training_settings(cfg), [toy_ase_model()], "flap4", [0, 1, 2], stream=open("/dev/null", "w"))
    assert [r.ensemble_size for r in runs] == [3, 3, 3]
    assert all(r.env_steps == 8 * 500 and len(r.history) >= 4 and len(r.checkpoints) == 1 for r in runs)
    weights = [th.cat([p.flatten() for p in r.model.actor.parameters()]) for r in runs]
    assert not th.equal(weights[0], weights[1]) and not th.equal(weights[1], weights[2])
    # the seed-0 member alone: a different (but equally valid) random stream, same initial networks
    alone = train_policies(training_settings(cfg), [toy_ase_model()], "flap4", [0], stream=open("/dev/null", "w"))[0]
    assert alone.ensemble_size == 1 and alone.gradient_updates == runs[0].gradient_updates
    save_sb3_model(runs[1].model, tmp_path / "model.zip")
    loaded = GLASAC.load(tmp_path / "model.zip", device="cpu")
    assert loaded._n_updates == runs[1].gradient_updates and loaded.num_timesteps == 8 * 500
    assert all(th.equal(a, b) for a, b in zip(loaded.critic_target.parameters(),
                                              runs[1].model.critic_target.parameters()))


@pytest.mark.parametrize("override, key", [
    ("train.schedule.n_envs=0", "train.schedule.n_envs"),
    ("train.sac.gamma=1.5", "train.sac.gamma"),
    ("train.observation.flap_scale_deg=0", "train.observation.flap_scale_deg"),
    ("train.sac.ent_coef_learning_rate=0", "train.sac.ent_coef_learning_rate"),
    ("train.sac.n_step_returns=0", "train.sac.n_step_returns"),
    ("train.sac.initial_std=0", "train.sac.initial_std"),
    ("train.sac.odd_actor=maybe", "train.sac.odd_actor"),
    ("train.policy_selection=best", "train.policy_selection"),
    ("train.backend=jax", "train.backend"),
])
def test_bad_training_config_fails_before_training(override, key):
    with pytest.raises(ConfigError) as excinfo:
        train_policy(training_settings(compose_config(TINY + override.split())), [toy_ase_model()], "flap4")
    assert key in str(excinfo.value)


def test_the_training_curve_has_one_point_per_episodes_worth_of_collected_steps():
    cfg = compose_config(TINY + ["train.checkpoints=1"])
    run = train_policy(training_settings(cfg), [toy_ase_model()], "flap4", stream=open("/dev/null", "w"))
    # 4 copies, 8 episodes of work: 8 points, whether or not episodes completed; each copy runs one partial
    # (staggered) episode and one or two complete ones
    assert [h["episode"] for h in run.history] == list(range(1, 9))
    assert [h["env_steps"] for h in run.history] == [500 * k for k in range(1, 9)]
    assert 4 <= run.complete_episodes <= 8
    assert all(np.isfinite(h["q0"]) and h["wrbm_p2p"] > 0 for h in run.history)
    assert len(run.checkpoints) == 1 and run.checkpoints[0]["env_steps"] == 8 * 500


def test_a_training_shorter_than_an_episode_per_copy_still_has_its_curve():
    """The default recipe's shape: more copies than episodes (12 on 20), so no copy completes an episode; the
    curve still has one point per episode's worth of steps, for every seed of a fast ensemble."""
    cfg = compose_config(TINY + ["train.checkpoints=0", "train.backend=fast", "train.schedule.n_envs=10",
                                 "train.sac.episodes=4"])
    runs = train_policies(training_settings(cfg), [toy_ase_model()], "flap4", [0, 1], stream=open("/dev/null", "w"))
    for run in runs:
        assert run.complete_episodes == 0
        assert [h["episode"] for h in run.history] == [1, 2, 3, 4]
        assert all(np.isfinite(h["reward"]) and h["wrbm_p2p"] > 0 for h in run.history)
    assert runs[0].history != runs[1].history


def _temperature_change(overrides, backend):
    """|change of log(entropy coefficient)| over a tiny training, and the optimisers' final learning rates."""
    cfg = compose_config(TINY + ["train.checkpoints=0", f"train.backend={backend}"] + overrides)
    run = train_policy(training_settings(cfg), [toy_ase_model()], "flap4", stream=open("/dev/null", "w"))
    model = run.model
    return (abs(float(model.log_ent_coef.detach())), model.ent_coef_optimizer.param_groups[0]["lr"],
            model.actor.optimizer.param_groups[0]["lr"], model.critic.optimizer.param_groups[0]["lr"])


@pytest.mark.parametrize("backend", ["sb3", "fast"])
def test_entropy_coefficient_learns_at_its_own_rate(backend):
    own, own_rate, actor_rate, critic_rate = _temperature_change(
        ["train.sac.learning_rate=1e-4", "train.sac.ent_coef_learning_rate=3e-4"], backend)
    assert (own_rate, actor_rate, critic_rate) == (3e-4, 1e-4, 1e-4)
    shared, shared_rate, _, _ = _temperature_change(
        ["train.sac.learning_rate=1e-4", "train.sac.ent_coef_learning_rate=null"], backend)
    assert shared_rate == 1e-4
    # Early in training the entropy is far above its target, so Adam moves log(alpha) by about one learning
    # rate per update in the same direction: three times the rate gives about three times the change.
    assert own / shared == pytest.approx(3.0, rel=0.15)


def test_n_step_returns_select_sb3s_n_step_buffer():
    from stable_baselines3.common.buffers import NStepReplayBuffer

    from pipeline.control.env import GLAVecEnv, training_plant
    from pipeline.config import training_settings
    from pipeline.control.task import task_for
    from pipeline.control.training import build_agent, schedule_from_config

    model = toy_ase_model()
    for n_step, expected in ((1, False), (4, True)):
        cfg = compose_config(TINY + ["train.backend=sb3", f"train.sac.n_step_returns={n_step}"])
        task = task_for(training_settings(cfg), model.dt, "flap4")
        env = GLAVecEnv([training_plant(model, task)], task, 2)
        agent = build_agent(cfg.train, env, schedule_from_config(cfg.train), seed=0)
        assert isinstance(agent.replay_buffer, NStepReplayBuffer) == expected
        if expected:
            assert agent.replay_buffer.n_steps == n_step and agent.replay_buffer.gamma == agent.gamma


def test_initial_std_sets_the_exploration_noise_of_a_new_actor():
    import torch as th

    from pipeline.control.env import GLAVecEnv, training_plant
    from pipeline.config import training_settings
    from pipeline.control.task import task_for
    from pipeline.control.training import build_agent, schedule_from_config

    model = toy_ase_model()
    cfg = compose_config(TINY + ["train.sac.initial_std=0.1", "train.sac.odd_actor=true"])
    task = task_for(training_settings(cfg), model.dt, "flaps34")
    agent = build_agent(cfg.train, GLAVecEnv([training_plant(model, task)], task, 2),
                        schedule_from_config(cfg.train), seed=0)
    obs = th.as_tensor(np.random.default_rng(0).standard_normal((200, len(task.observation_names))),
                       dtype=th.float32)
    mean, log_std, _ = agent.actor.get_action_dist_params(obs)
    np.testing.assert_allclose(log_std.exp().detach().numpy(), 0.1, rtol=0.05)
    # odd actor: the mean of -o is minus the mean of o
    mirrored, _, _ = agent.actor.get_action_dist_params(-obs)
    np.testing.assert_allclose(mirrored.detach().numpy(), -mean.detach().numpy(), atol=1e-6)


def test_policy_selection_exports_the_latest_stable_checkpoint():
    """select_policy loads the weights of the latest checkpoint with a stable linearised loop."""
    import copy

    import torch as th

    from pipeline.control.training import TrainingRun, select_policy

    cfg = compose_config(TINY + ["train.checkpoints=3", "train.policy_selection=final"])
    run = train_policy(training_settings(cfg), [toy_ase_model()], "flap4", stream=open("/dev/null", "w"))
    assert len(run.checkpoints) == 3 and run.selection["policy_selection"] == "final"
    assert all(np.isfinite(c["checkpoint_spectral_radius"]) for c in run.checkpoints)
    final_state = copy.deepcopy(run.model.actor.state_dict())
    # pretend only the first checkpoint was stable
    for c, radius in zip(run.checkpoints, (0.99, 1.02, 1.05)):
        c["checkpoint_spectral_radius"] = c["checkpoint_spectral_radius_max"] = radius
    chosen = select_policy(run, "last_stable")
    assert chosen["selected_checkpoint"] == 1 and chosen["selected_is_stable"]
    loaded = run.model.actor.state_dict()
    first = run.checkpoints[0]["actor_state"]
    assert all(th.equal(loaded[k], first[k]) for k in first)
    assert not all(th.equal(loaded[k], final_state[k]) for k in final_state)
    # none stable: the final actor is kept and flagged
    run2 = TrainingRun(model=run.model, task=run.task, checkpoints=[
        {**run.checkpoints[-1], "checkpoint_spectral_radius": 1.1, "checkpoint_spectral_radius_max": 1.1}])
    assert select_policy(run2, "last_stable")["selected_is_stable"] is False
    with pytest.raises(ConfigError, match="train.policy_selection"):
        select_policy(run, "best")


def test_linearised_spectral_radius_of_a_static_gain():
    """A static flap-deflection feedback u = k delta on the first-order actuator: pole a + b k (discrete)."""
    from pipeline.control.chirp_check import linearised_spectral_radius

    model = toy_ase_model(n_modes=1)

    class FlapFeedback:
        observation_names = ("acc_5a", "flap4")
        command_names = ("flap4_cmd",)

        def __init__(self, k):
            self.k = k

        def reset(self, n):
            pass

        def __call__(self, obs):
            return self.k * obs[:, 1:2]

    i = model.states.index("act4") if "act4" in model.states else [j for j, g in enumerate(model.state_groups)
                                                                  if g == "actuator"][-1]
    a, b = model.Ad[i, i], model.Bd[i, model.inputs.index("flap4_cmd")]
    assert linearised_spectral_radius(model, FlapFeedback(0.0)) < 1.0
    k_unstable = (1.0 - a) / b * 1.5  # the actuator pole a + b k moves past z = 1
    assert linearised_spectral_radius(model, FlapFeedback(k_unstable)) == pytest.approx(a + b * k_unstable,
                                                                                       rel=1e-6)


def test_policy_selection_prefers_checkpoints_stable_at_every_check_airspeed():
    from pipeline.control.training import TrainingRun, select_policy

    cfg = compose_config(TINY + ["train.checkpoints=3", "train.policy_selection=final"])
    run = train_policy(training_settings(cfg), [toy_ase_model()], "flap4", stream=open("/dev/null", "w"),
                       check_models=[toy_ase_model(), toy_ase_model(airspeed=40.0)])
    assert all("checkpoint_spectral_radius_max" in c for c in run.checkpoints)
    # stable at the training airspeed: 1, 2, 3; at every check airspeed: only 2
    for c, (own, worst) in zip(run.checkpoints, ((0.99, 1.01), (0.99, 0.995), (0.98, 1.02))):
        c["checkpoint_spectral_radius"], c["checkpoint_spectral_radius_max"] = own, worst
    chosen = select_policy(TrainingRun(model=run.model, task=run.task, checkpoints=run.checkpoints), "last_stable")
    assert chosen["selected_checkpoint"] == 2 and chosen["selected_is_stable_at_all_check_airspeeds"]
    run.checkpoints[1]["checkpoint_spectral_radius_max"] = 1.03  # none robust: latest stable at 30 m/s
    chosen = select_policy(TrainingRun(model=run.model, task=run.task, checkpoints=run.checkpoints), "last_stable")
    assert chosen["selected_checkpoint"] == 3 and not chosen["selected_is_stable_at_all_check_airspeeds"]


def test_the_fast_loop_calls_its_monitors_only_when_they_have_something_to_do(monkeypatch):
    """The fast loop skips the monitors at batched steps where none has a curve point, loss dump, checkpoint or
    progress line due and no episode ended; the monitors record exactly what they record when called at every
    step (curve, complete episodes, checkpoints), with far fewer calls."""
    import os

    from pipeline.control import training

    cfg = compose_config(TINY + ["train.backend=fast", "train.sac.episodes=6"])
    calls = []
    on_step = training.TrainingMonitor.on_step

    def counted(self):
        calls.append(self.num_timesteps)
        return on_step(self)

    def trained():
        calls.clear()
        runs = train_policies(training_settings(cfg), [toy_ase_model()], "flap4", [0, 1],
                              stream=open(os.devnull, "w"))
        seen = [(r.history, r.complete_episodes,
                 [{k: v for k, v in c.items() if np.isscalar(v) and "wall" not in k} for c in r.checkpoints])
                for r in runs]
        return json.dumps(seen, sort_keys=True), len(calls)

    monkeypatch.setattr(training.TrainingMonitor, "on_step", counted)
    skipping, skipping_calls = trained()
    fast_on_step = training._FastCallback.on_step

    def every_step(self, learner, env_steps, finished):
        self._due_steps = -1        # always due
        fast_on_step(self, learner, env_steps, finished)

    monkeypatch.setattr(training._FastCallback, "on_step", every_step)
    every, every_calls = trained()
    assert skipping == every
    assert every_calls == 2 * 6 * 500 // 4          # two monitors, one call per batched step of 4 copies
    assert skipping_calls < every_calls / 2           # a loss dump every 4 batched steps in this tiny run
