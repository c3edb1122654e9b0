"""Stage ``train``: train one SAC GLA policy for an actuator set, export it, and record it in MLflow.

Usage::

    python -m pipeline.control.train [ACTUATOR_SET]      # default: train.actuator_set of params.yaml

Reads ``params.yaml`` and the ASE model ``<paths.models>/ase_<train.airspeed_ms>ms.nc`` (all of
``train.robust.airspeeds_ms`` with airspeed randomisation), the models at ``flow.airspeeds_ms`` for the policy
selection and, with ``train.policy_selection: gates``, the identified actuators
(``<paths.actuators>/<verify.identified_file>``). Trains ``train.seeds.count`` seeds and exports the policy of
the one chosen by ``train.seeds.export`` (:mod:`pipeline.control.seeds`). Writes, for ``<set>``:

- ``<paths.policies>/<set>/``: ``sac_model.zip`` (SB3), ``actor.pt`` (TorchScript, deterministic actor),
  ``actor_numpy.npz`` (controller file, kind ``sac_numpy_actor``), ``training_history.json``;
- ``<paths.metrics>/train_<set>.json``; ``<paths.plots>/train/<set>/*.png``;
- one MLflow run named ``<set>`` in experiment ``mlflow.experiment``, with a child run ``<set>/seed<k>`` per seed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, PARAMS_FILE, config_hash, load_params
from pipeline.control.evaluation import training_metrics
from pipeline.control.export import (numpy_actor_from_sb3, save_sb3_model, save_torchscript,
                                     torchscript_actor_from_sb3)
from pipeline.control.task import task_from_config
from pipeline.control.seeds import SeedSettings, exported_seed, seeds_summary
from pipeline.control.training import GatesNotPassed, schedule_from_config, selection_from_config, train_policy
from pipeline.control.training_plots import plot_attenuation, plot_state_trajectories, plot_training_statistics
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.io.atomic import write_json


def policy_dir(cfg, actuator_set: str) -> Path:
    return REPO_ROOT / cfg.paths.policies / actuator_set


def load_training_models(cfg) -> list:
    """The training model first, then (with airspeed randomisation) the other airspeeds."""
    speeds = [float(cfg.train.airspeed_ms)]
    if cfg.train.robust.randomise_airspeed:
        speeds += [float(v) for v in cfg.train.robust.airspeeds_ms if float(v) != speeds[0]]
    return [load_ase_model(model_path(REPO_ROOT / cfg.paths.models, v)) for v in speeds]


def load_check_models(cfg, loaded: list) -> list:
    """The models at the verification airspeeds (``flow.airspeeds_ms``) that the policy selection checks the
    linearised loop on; models already in ``loaded`` are reused, missing files are skipped."""
    by_speed = {float(m.airspeed): m for m in loaded}
    for v in cfg.flow.airspeeds_ms:
        path = model_path(REPO_ROOT / cfg.paths.models, float(v))
        if float(v) not in by_speed and Path(path).exists():
            by_speed[float(v)] = load_ase_model(path)
    return [by_speed[v] for v in sorted(by_speed)]


EXIT_GATES_NOT_PASSED = 3
"""Exit status of the stage when no checkpoint passes the deployment gates (``train.selection.on_no_pass: fail``)."""

# Per-seed metrics summarised over the seeds (median, IQM, bootstrap interval) in ``seeds.<key>``: the linear
# training metrics and, with gate selection, the gate quantities of each seed's exported checkpoint.
SEED_METRICS = ("wrbm_reduction_pct_8p6hz", "chirp_max_attenuation_db", "rest_flap_offset_deg")
SEED_GATE_PREFIXES = ("wrbm_reduction_pct_", "gain_margin_db_", "phase_margin_deg_", "calm_air_flap_std_deg_nonlinear",
                      "one_minus_cos_attenuation_db_max", "rate_limit_wrbm_increase_pct",
                      "sequential_max_switch_overshoot_pct", "chirp_max_attenuation_db_",
                      "chirp_max_amplification_db_gated_")


def _seed_keys(per_seed: list[dict]) -> list[str]:
    keys = list(SEED_METRICS)
    for key in per_seed[0]:
        gate_key = key.removeprefix("selected_")
        if key.startswith("selected_") and gate_key.startswith(SEED_GATE_PREFIXES) and "frequency" not in gate_key:
            keys.append(key)
    return keys


def run_stage(cfg, actuator_set: str, models: list, params_file: Path | None = PARAMS_FILE,
              check_models: list | None = None) -> dict:
    """Train (``train.seeds.count`` seeds), export the policy of the seed chosen by ``train.seeds.export``,
    evaluate, plot and track; returns the metrics written. ``check_models`` (default :func:`load_check_models`):
    the models the policy selection checks on. MLflow: one parent run named ``<set>``, one child run per seed."""
    from omegaconf import OmegaConf
    from stable_baselines3.common.logger import Logger

    from pipeline.control import tracking

    # Validate everything before the (long) training starts.
    task_from_config(cfg, models[0].dt, actuator_set)
    schedule_from_config(cfg.train)
    selection = selection_from_config(cfg)
    seed_settings = SeedSettings.from_config(cfg.train.get("seeds"))

    uri = tracking.tracking_uri(cfg, REPO_ROOT)
    tracking.use_experiment(uri, str(cfg.mlflow.experiment), REPO_ROOT / str(cfg.train.mlflow_artifacts))
    out_dir = policy_dir(cfg, actuator_set)
    plot_dir = REPO_ROOT / cfg.paths.plots / "train" / actuator_set
    if check_models is None:
        check_models = load_check_models(cfg, models)
    gate_plant = None
    if selection.mode == "gates":
        from pipeline.verification.plant import verification_plant

        gate_plant = verification_plant(cfg, REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file))
    seeds = [int(cfg.seed) + i for i in range(seed_settings.count)]
    with tracking.mlflow.start_run(run_name=actuator_set):
        tracking.log_config(OmegaConf.to_container(cfg, resolve=True))
        tracking.mlflow.set_tags({"actuator_set": actuator_set, "config_hash": config_hash(cfg),
                                  "seeds": ",".join(map(str, seeds))})
        runs, per_seed = [], []
        for seed in seeds:
            seed_cfg = OmegaConf.merge(cfg, {"seed": seed})
            with tracking.mlflow.start_run(run_name=f"{actuator_set}/seed{seed}", nested=True):
                tracking.mlflow.set_tags({"actuator_set": actuator_set, "seed": str(seed)})
                run = train_policy(seed_cfg, models, actuator_set, log_metrics=tracking.mlflow.log_metrics,
                                   sb3_logger=Logger(folder=None, output_formats=[tracking.MLflowOutputFormat()]),
                                   check_models=check_models, gate_plant=gate_plant)
                task = run.task
                actor = numpy_actor_from_sb3(run.model, task.observation_scale, task.max_deflection,
                                             task.observation_names, task.command_names, task.dt)
                seed_metrics, harmonic, chirp = training_metrics(models[0], actor, cfg.gust)
                seed_metrics.update(seed=seed, train_wall_s=run.train_wall_s,
                                    **{k: v for k, v in run.selection.items() if v is not None})
                _log_selection(tracking.mlflow, run.selection)
                tracking.mlflow.log_metrics(_numeric(seed_metrics))
                runs.append((run, actor, harmonic, chirp))
                per_seed.append(seed_metrics)

        index, reason = exported_seed(per_seed, seed_settings)
        run, numpy_actor, harmonic, chirp = runs[index]
        task = run.task
        numpy_actor.save(out_dir / "actor_numpy.npz")
        save_torchscript(torchscript_actor_from_sb3(run.model, task.observation_scale, task.max_deflection),
                         out_dir / "actor.pt")
        save_sb3_model(run.model, out_dir / "sac_model.zip")
        write_json(out_dir / "training_history.json", {
            "seeds": seeds, "exported_seed": seeds[index], "episodes": run.history,
            "checkpoints": [_checkpoint_record(c) for c in run.checkpoints],
            "per_seed": [{"seed": sd, "metrics": m, "checkpoints": [_checkpoint_record(c) for c in r.checkpoints]}
                         for sd, m, (r, *_rest) in zip(seeds, per_seed, runs)]})

        metrics = dict(per_seed[index])
        metrics.update(actuator_set=actuator_set, train_wall_s=sum(m["train_wall_s"] for m in per_seed),
                       env_steps=run.env_steps, gradient_updates=run.gradient_updates, episodes=run.episodes,
                       complete_episodes=len(run.history), n_envs=schedule_from_config(cfg.train).n_envs)
        metrics["seeds"] = {"count": len(seeds), "exported_seed": seeds[index], "export_rule": seed_settings.export,
                            "export_reason": reason,
                            "passing_gates": sum(m.get("selected_passes_gates") is True for m in per_seed),
                            **seeds_summary(per_seed, _seed_keys(per_seed), seed_settings)}
        write_json(REPO_ROOT / cfg.paths.metrics / f"train_{actuator_set}.json", metrics)

        title = f"SAC GLA, {actuator_set}"
        figures = [plot_training_statistics(run.history, plot_dir / "training_statistics.png", title),
                   plot_state_trajectories(run.checkpoints, plot_dir / "state_trajectories.png", title),
                   plot_attenuation(chirp, harmonic, plot_dir / "wrbm_attenuation.png", title)]

        _log_selection(tracking.mlflow, run.selection)
        tracking.mlflow.set_tags({"exported_seed": str(seeds[index]), "seed_export_reason": reason})
        tracking.mlflow.log_metrics(_numeric(metrics))
        tracking.mlflow.log_metrics({f"seeds.{k}.{stat}": float(v) for k, block in metrics["seeds"].items()
                                     if isinstance(block, dict) for stat, v in block.items()})
        for path in [out_dir / "sac_model.zip", out_dir / "actor.pt", out_dir / "actor_numpy.npz"]:
            tracking.mlflow.log_artifact(str(path), artifact_path="policy")
        for path in figures:
            tracking.mlflow.log_artifact(str(path), artifact_path="figures")
        if params_file is not None and Path(params_file).exists():
            tracking.mlflow.log_artifact(str(params_file), artifact_path="config")
    return metrics


def _numeric(metrics: dict) -> dict:
    return {k: float(v) for k, v in metrics.items() if isinstance(v, (int, float)) and np.isfinite(v)}


def _checkpoint_record(checkpoint: dict) -> dict:
    """The JSON-able part of a checkpoint: its scalars and the list of gates it missed."""
    record = {k: v for k, v in checkpoint.items() if np.isscalar(v)}
    if "gates_missed" in checkpoint:
        record["gates_missed"] = list(checkpoint["gates_missed"])
    return record


def _log_selection(mlflow, selection: dict) -> None:
    """Why this policy: the selection rule, its reason and the gates missed, as tags of the active run."""
    tags = {"policy_selection": str(selection.get("policy_selection"))}
    if "selection_reason" in selection:
        tags["selection_reason"] = selection["selection_reason"]
        tags["selected_gates_missed"] = "; ".join(selection.get("selected_gates_missed", [])) or "none"
    mlflow.set_tags(tags)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("actuator_set", nargs="?", help="key of train.actuator_sets (default train.actuator_set)")
    args = parser.parse_args(argv)
    cfg = load_params()
    actuator_set = args.actuator_set or str(cfg.train.actuator_set)
    try:
        metrics = run_stage(cfg, actuator_set, load_training_models(cfg))
    except GatesNotPassed as err:
        # a result, not a bug: one line and its own exit status
        print(f"train {actuator_set}: {err}", file=sys.stderr)
        sys.exit(EXIT_GATES_NOT_PASSED)
    print({k: metrics[k] for k in ("wrbm_reduction_pct_8p6hz", "chirp_max_attenuation_db",
                                   "chirp_max_attenuation_hz", "train_wall_s") if k in metrics}, file=sys.stderr)


if __name__ == "__main__":
    main()
