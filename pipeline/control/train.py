"""Stage ``train``: train one SAC GLA policy for an actuator set, export it, and record it in MLflow.

Usage::

    python -m pipeline.control.train [ACTUATOR_SET]      # default: train.actuator_set of params.yaml

Reads ``params.yaml`` and the ASE model ``<paths.models>/ase_<train.airspeed_ms>ms.nc`` (all of
``train.robust.airspeeds_ms`` with airspeed randomisation). Writes, for ``<set>``:

- ``<paths.policies>/<set>/``: ``sac_model.zip`` (SB3), ``actor_numpy.npz`` (the deterministic actor, controller
  file of kind ``sac_numpy_actor``), its deployment forms ``actor.onnx`` and ``c/gla_<set>.h`` + ``c/gla_<set>.c``
  (:mod:`pipeline.control.deploy`), ``training_history.json``;
- ``<paths.metrics>/train_<set>.json``; ``<paths.plots>/train/<set>/*.png``;
- one MLflow run named ``train <set> seed<seed> [<DVC experiment>]`` in experiment ``mlflow.experiment`` of the
  project's store (:mod:`pipeline.control.tracking`), its curves on one step axis (environment steps); the
  policy logged as an MLflow pyfunc model and registered as ``gla-<set>`` (a new version per training);
- ``<paths.metrics>/timings/train_<set>.json``: the wall time of the stage and of the training loop
  (``train_wall_s``), which are not results and so not in the metrics.

The files appear together or not at all (:class:`~pipeline.io.stage.Stage`): a failed or killed training
leaves the previous policy, figures and metrics as they were; its MLflow run ends ``FAILED`` or ``KILLED``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, PARAMS_FILE, load_params
from pipeline.control.evaluation import training_metrics
from pipeline.control.deploy import c_export_name, log_policy_model, save_c, save_onnx
from pipeline.control.export import numpy_actor_from_sb3, save_sb3_model
from pipeline.control.task import task_from_config
from pipeline.control.training import schedule_from_config, train_policy
from pipeline.control.training_plots import plot_attenuation, plot_state_trajectories, plot_training_statistics
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.io.atomic import write_json
from pipeline.io.stage import Stage, stage_main


def policy_dir(cfg, actuator_set: str) -> Path:
    return REPO_ROOT / cfg.paths.policies / actuator_set


def load_training_models(cfg) -> list:
    """The training model first, then (with airspeed randomisation) the other airspeeds."""
    speeds = [float(cfg.train.airspeed_ms)]
    if cfg.train.robust.randomise_airspeed:
        speeds += [float(v) for v in cfg.train.robust.airspeeds_ms if float(v) != speeds[0]]
    return [load_ase_model(model_path(REPO_ROOT / cfg.paths.models, v)) for v in speeds]


def identified_actuators_path(cfg) -> Path:
    """The identify stage's actuator file, which ``train.plant.actuators: identified`` trains with."""
    return REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file)


def load_check_models(cfg, loaded: list) -> list:
    """The models at the verification airspeeds (``flow.airspeeds_ms``) that the policy selection checks the
    linearised loop on; models already in ``loaded`` are reused, missing files are skipped."""
    by_speed = {float(m.airspeed): m for m in loaded}
    for v in cfg.flow.airspeeds_ms:
        path = model_path(REPO_ROOT / cfg.paths.models, float(v))
        if float(v) not in by_speed and Path(path).exists():
            by_speed[float(v)] = load_ase_model(path)
    return [by_speed[v] for v in sorted(by_speed)]


def run_stage(cfg, actuator_set: str, models: list, params_file: Path | None = PARAMS_FILE,
              check_models: list | None = None) -> dict:
    """Train, export, evaluate, plot and track one policy; returns the metrics written. ``check_models``
    (default :func:`load_check_models`): the models the policy selection checks stability on."""
    from omegaconf import OmegaConf
    from stable_baselines3.common.logger import Logger

    from pipeline.control import tracking
    from pipeline.progress import logger

    log = logger("train")

    # Validate everything before the (long) training starts.
    task_from_config(cfg, models[0].dt, actuator_set)
    schedule_from_config(cfg.train)

    metrics_file = REPO_ROOT / cfg.paths.metrics / f"train_{actuator_set}.json"
    with Stage(f"train@{actuator_set}", dirs=[policy_dir(cfg, actuator_set),
                                            REPO_ROOT / cfg.paths.plots / "train" / actuator_set],
               files=[metrics_file], timings_dir=REPO_ROOT / cfg.paths.metrics / "timings") as stage, \
            tracking.stage_run(cfg, "train", (actuator_set, f"seed{int(cfg.seed)}"), actuator_set=actuator_set) as mlrun:
        out_dir = stage.out(policy_dir(cfg, actuator_set))
        plot_dir = stage.out(REPO_ROOT / cfg.paths.plots / "train" / actuator_set)
        tracking.log_config(OmegaConf.to_container(cfg, resolve=True))
        if check_models is None:
            check_models = load_check_models(cfg, models)
        run = train_policy(cfg, models, actuator_set, log_metrics=tracking.mlflow.log_metrics,
                           sb3_logger=Logger(folder=None, output_formats=[tracking.MLflowOutputFormat()]),
                           check_models=check_models, identified_path=identified_actuators_path(cfg))
        task = run.task

        numpy_actor = numpy_actor_from_sb3(run.model, task.observation_scale, task.max_deflection,
                                           task.observation_names, task.command_names, task.dt)
        numpy_actor.save(out_dir / "actor_numpy.npz")
        save_onnx(numpy_actor, out_dir / "actor.onnx")
        c_files = save_c(numpy_actor, out_dir / "c", c_export_name(actuator_set))
        save_sb3_model(run.model, out_dir / "sac_model.zip")
        write_json(out_dir / "training_history.json", {
            "episodes": run.history,
            "checkpoints": [{k: v for k, v in c.items() if np.isscalar(v)} for c in run.checkpoints]})

        log.info("exported %s; evaluating it on the training model (harmonic gust, chirp)", actuator_set)
        metrics, harmonic, chirp = training_metrics(models[0], numpy_actor, cfg.gust)
        metrics.update(actuator_set=actuator_set, env_steps=run.env_steps,
                       gradient_updates=run.gradient_updates, episodes=run.episodes,
                       complete_episodes=len(run.history), n_envs=schedule_from_config(cfg.train).n_envs,
                       **{k: v for k, v in run.selection.items() if v is not None})
        write_json(stage.out(metrics_file), metrics)
        stage.record(train_wall_s=round(run.train_wall_s, 3))

        title = f"SAC GLA, {actuator_set}"
        figures = [plot_training_statistics(run.history, plot_dir / "training_statistics.png", title),
                   plot_state_trajectories(run.checkpoints, plot_dir / "state_trajectories.png", title),
                   plot_attenuation(chirp, harmonic, plot_dir / "wrbm_attenuation.png", title)]

        tracking.mlflow.log_metrics({k: float(v) for k, v in metrics.items() if isinstance(v, (int, float))})
        tracking.mlflow.log_metric("train_wall_s", float(run.train_wall_s))
        for path in [out_dir / "sac_model.zip", out_dir / "actor.onnx", out_dir / "actor_numpy.npz"]:
            tracking.mlflow.log_artifact(str(path), artifact_path="policy")
        for path in c_files:
            tracking.mlflow.log_artifact(str(path), artifact_path="policy/c")
        log.info("logging the run and registering the policy as MLflow model gla-%s", actuator_set)
        log_policy_model(numpy_actor, out_dir / "actor.onnx", actuator_set,
                         tags={k: v for k, v in tracking.mlflow.get_run(mlrun.info.run_id).data.tags.items()
                               if k in ("config_hash", "seed", "dvc.exp.name", "dvc.exp.baseline_rev")})
        for path in figures:
            tracking.mlflow.log_artifact(str(path), artifact_path="figures")
        if params_file is not None and Path(params_file).exists():
            tracking.mlflow.log_artifact(str(params_file), artifact_path="config")
    return {**metrics, "train_wall_s": run.train_wall_s}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("actuator_set", nargs="?", help="key of train.actuator_sets (default train.actuator_set)")
    args = parser.parse_args(argv)

    def body() -> dict:
        cfg = load_params()
        actuator_set = args.actuator_set or str(cfg.train.actuator_set)
        return run_stage(cfg, actuator_set, load_training_models(cfg))

    metrics = stage_main(f"train@{args.actuator_set}" if args.actuator_set else "train", body)
    print({k: metrics[k] for k in ("wrbm_reduction_pct_8p6hz", "chirp_max_attenuation_db",
                                   "chirp_max_attenuation_hz", "train_wall_s") if k in metrics}, file=sys.stderr)


if __name__ == "__main__":
    main()
