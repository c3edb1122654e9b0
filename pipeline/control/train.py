"""Stage ``train``: train one SAC GLA policy for an actuator set, export it, and record it in MLflow.

Usage::

    python -m pipeline.control.train [ACTUATOR_SET]      # default: train.actuator_set of params.yaml

Reads ``params.yaml`` and the ASE model ``<paths.models>/ase_<flow.airspeed_ms>ms.nc`` (all of
``train.robust.airspeeds_ms`` with airspeed randomisation). Writes, for ``<set>``:

- ``<paths.policies>/<set>/``: ``sac_model.zip`` (SB3), ``actor_numpy.npz`` (the deterministic actor, controller
  file of kind ``sac_numpy_actor``), its deployment forms ``actor.onnx`` and ``c/gla_<set>.h`` + ``c/gla_<set>.c``
  (:mod:`pipeline.control.deploy`), ``training_history.json``;
- ``<paths.metrics>/train_<set>.json``; ``<paths.plots>/train/<set>/*.png``;
- one MLflow run named ``train <set> seed<seed> [<DVC experiment>]`` in experiment ``mlflow.experiment`` of the
  project's store (:mod:`pipeline.control.tracking`), its curves on one step axis (environment steps); the
  policy logged as an MLflow pyfunc model and registered as ``gla-<set>`` (a new version per training, tagged and
  aliased by :mod:`pipeline.control.registry`: ``@champion`` from a workspace ``dvc repro`` on a clean commit);
- ``<paths.metrics>/timings/train_<set>.json``: the wall time of the stage and of the training loop
  (``train_wall_s``; per seed ``train_wall_s_seed<k>``), split into the checkpoints' gate evaluations
  (``checkpoint_gates_wall_s``, all seeds) and the rest (``learning_wall_s``: collection, updates, logging),
  which are not results and so not in the metrics.

Seeds (:mod:`pipeline.control.seeds`): ``train.seeds.count`` trainings with seeds ``seed, seed + 1, ...`` (one
ensemble with ``train.backend: fast``); the exported policy is that of the seed chosen by ``train.seeds.export``;
``seeds.<metric>.median/iqm/ci_low/ci_high`` in the metrics; with several seeds a parent MLflow run
``train <set>`` with one child run ``train <set> seed<k>`` per seed. Policy selection by deployment gates
(``train.policy_selection: gates``, :mod:`pipeline.control.gates`): when no checkpoint passes -- with several
seeds, when no seed has a passing checkpoint (a seed without one is a statistic, logged, and not exported) --,
the stage ends with exit status 8 and one line naming the gates missed (``train.selection.on_no_pass: warn``
exports the closest checkpoint with a loud warning instead).

The files appear together or not at all (:class:`~pipeline.io.stage.Stage`): a failed or killed training
leaves the previous policy, figures and metrics as they were; its MLflow run ends ``FAILED`` or ``KILLED``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

import numpy as np

from pipeline.config import (REPO_ROOT, PARAMS_FILE, config_for_actuator_set, load_params, run_context,
                             training_settings)
from pipeline.control.evaluation import training_metrics
from pipeline.control import registry
from pipeline.control.deploy import c_export_name, log_policy_model, registered_model_name, save_c, save_onnx
from pipeline.control.export import save_sb3_model, task_actor
from pipeline.control.task import make_task
from pipeline.control.seeds import SeedSettings, exported_seed, seeds_summary
from pipeline.control.training import (GatesNotPassed, check_backend, gates_not_passed_message,
                                       report_gates_not_passed, schedule_from_config, selection_settings,
                                       train_policies, train_policy)
from pipeline.control.training_plots import plot_attenuation, plot_state_trajectories, plot_training_statistics
from pipeline.io import metric_keys as keys
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.settings import FlowConfig, group
from pipeline.io.atomic import write_json
from pipeline.io.provenance import CONFIG_ATTR, check_made_with
from pipeline.settings.model import models_made_with
from pipeline.io.headline import summary_file, write_metrics
from pipeline.io.stage import EXIT_STATUS, Stage, stage_main
from pipeline.progress import logger
from pipeline.model.responses import reference_frequency


EXIT_GATES_NOT_PASSED = 8
"""Exit status of the stage when no checkpoint passes the deployment gates (``train.selection.on_no_pass: fail``)."""
EXIT_STATUS.setdefault(GatesNotPassed, EXIT_GATES_NOT_PASSED)

# Per-seed metrics summarised over the seeds (median, IQM, bootstrap interval) in ``seeds.<key>``: the linear
# training metrics and, with gate selection, the gate quantities of each seed's exported checkpoint.
SEED_GATE_PREFIXES = ("wrbm_reduction_pct_", "gain_margin_db_", "phase_margin_deg_", "calm_air_flap_std_deg_nonlinear",
                      "one_minus_cos_attenuation_db_max", "rate_limit_wrbm_increase_pct",
                      "sequential_max_switch_overshoot_pct", "chirp_max_attenuation_db_",
                      "chirp_max_amplification_db_")


def _seed_keys(per_seed: list[dict], reference_hz: float) -> list[str]:
    keys_ = [keys.wrbm_reduction(reference_hz), "chirp_max_attenuation_db", "rest_flap_offset_deg"]
    for key in per_seed[0]:
        gate_key = key.removeprefix("selected_")
        if key.startswith("selected_") and gate_key.startswith(SEED_GATE_PREFIXES) and "frequency" not in gate_key:
            keys_.append(key)
    return keys_


def policy_dir(cfg, actuator_set: str) -> Path:
    return REPO_ROOT / cfg.paths.policies / actuator_set


def load_training_models(cfg) -> list:
    """The training model first, then (with airspeed randomisation) the other airspeeds."""
    speeds = [float(cfg.flow.airspeed_ms)]
    if cfg.train.robust.randomise_airspeed:
        speeds += [float(v) for v in cfg.train.robust.airspeeds_ms if float(v) != speeds[0]]
    return [checked_model(model_path(REPO_ROOT / cfg.paths.models, v), cfg) for v in speeds]


def checked_model(path: Path, cfg):
    """The ASE model at ``path``, checked to be made by the config groups of ``cfg`` it depends on (the same
    wing and model settings: :func:`pipeline.settings.model.models_made_with`); an :class:`InputError` names
    the first key that differs (e.g. models of the tiny profile under the full profile's params.yaml)."""
    model = load_ase_model(path)
    check_made_with(str(path), model.attrs.get(CONFIG_ATTR), models_made_with(cfg))
    return model


def gate_workers() -> int:
    """Worker processes for the checkpoint gates (:mod:`pipeline.control.gate_queue`): the second core when there
    is one (the learner uses one), else none; ``GLA_GATE_WORKERS`` overrides (0: in the training's process).
    An execution setting, not a result one: the numbers are the same either way, so it is not in the config."""
    value = os.environ.get("GLA_GATE_WORKERS")
    if value is not None:
        return max(0, int(value))
    return 1 if (os.cpu_count() or 1) > 1 else 0


def identified_actuators_path(cfg) -> Path:
    """The identify stage's actuator file, which ``train.plant.actuators: identified`` trains with."""
    return REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file)


def load_check_models(cfg, loaded: list) -> list:
    """The models at the verification airspeeds and the envelope grid (``flow.airspeeds_ms``,
    ``flow.envelope_airspeeds_ms``) that the policy selection checks the loop on; models already in ``loaded``
    are reused, missing files are skipped."""
    by_speed = {float(m.airspeed): m for m in loaded}
    for v in group(cfg.flow, FlowConfig, "flow").assembled_airspeeds():
        path = model_path(REPO_ROOT / cfg.paths.models, float(v))
        if float(v) not in by_speed and Path(path).exists():
            by_speed[float(v)] = checked_model(path, cfg)
    return [by_speed[v] for v in sorted(by_speed)]


def run_stage(cfg, actuator_set: str, models: list, params_file: Path | None = PARAMS_FILE,
              check_models: list | None = None) -> dict:
    """Train ``train.seeds.count`` seeds, export the policy of the seed chosen by ``train.seeds.export``,
    evaluate, plot and track; returns the metrics written (plus ``train_wall_s``). ``check_models`` (default
    :func:`load_check_models`): the models the policy selection checks on."""
    from omegaconf import OmegaConf
    from stable_baselines3.common.logger import Logger

    from pipeline.control import tracking
    from pipeline.progress import logger

    log = logger("train")

    # Validate everything before the (long) training starts.
    settings = training_settings(cfg)
    make_task(settings.train, settings.gust.chirp, models[0].dt, actuator_set)
    schedule_from_config(settings.train)
    selection = selection_settings(settings.train, settings.flow)
    seed_settings = SeedSettings.from_config(cfg.train.get("seeds"), actuator_set)
    seeds = [int(cfg.seed) + i for i in range(seed_settings.count)]
    reference_hz = reference_frequency(models[0], cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)
    if seed_settings.rank_metric is None:   # the linear training reduction at the wing's reference frequency
        seed_settings = dataclasses.replace(seed_settings, rank_metric=keys.wrbm_reduction(reference_hz))
    if check_models is None:
        check_models = load_check_models(cfg, models)
    gate_plant = None
    if selection.mode == "gates":
        from pipeline.sim.implementation import build_verification_plant

        gate_plant = build_verification_plant(settings.verify, settings.actuators, settings.seed,
                                              identified_actuators_path(cfg))
    # the plan, before the first progress line (which comes after train.progress_every_s)
    log.info(f"training {actuator_set}: {len(seeds)} seed(s) {seeds[0]}..{seeds[-1]}, {cfg.train.sac.episodes} "
             f"episodes, {cfg.train.get('backend', 'sb3')} backend, {cfg.train.checkpoints} checkpoints, "
             f"selection {selection.mode}")

    def evaluate_seed(seed: int, run):
        task = run.task
        actor = task_actor(run.model, task)
        with stage.timed("evaluation_s"):
            seed_metrics, harmonic, chirp = training_metrics(models[0], actor, cfg.gust, reference_hz)
        seed_metrics.update(seed=seed, **{k: v for k, v in run.selection.items() if v is not None})
        return (run, actor, harmonic, chirp), seed_metrics

    def train_one(seed: int):
        with tracking.buffered_metrics([tracking.mlflow.active_run().info.run_id]) as (curves,):
            run = train_policy(dataclasses.replace(settings, seed=seed), models, actuator_set, log_metrics=curves,
                               sb3_logger=Logger(folder=None, output_formats=[tracking.MLflowOutputFormat()]),
                               check_models=check_models, identified_path=identified_actuators_path(cfg),
                               gate_plant=gate_plant, report_no_pass=len(seeds) == 1,
                               gate_workers=gate_workers())
        with stage.timed("mlflow_s"):
            _log_selection(tracking.mlflow, run.selection)
        return evaluate_seed(seed, run)

    metrics_file = REPO_ROOT / cfg.paths.metrics / f"train_{actuator_set}.json"
    name = (actuator_set,) if len(seeds) > 1 else (actuator_set, f"seed{seeds[0]}")
    context = run_context(cfg)
    with Stage(f"train@{actuator_set}", dirs=[policy_dir(cfg, actuator_set),
                                            REPO_ROOT / cfg.paths.plots / "train" / actuator_set],
               files=[metrics_file, summary_file(metrics_file)],
               timings_dir=REPO_ROOT / cfg.paths.metrics / "timings") as stage, \
            tracking.stage_run(context, "train", name, actuator_set=actuator_set) as mlrun:
        out_dir = stage.out(policy_dir(cfg, actuator_set))
        plot_dir = stage.out(REPO_ROOT / cfg.paths.plots / "train" / actuator_set)
        with stage.timed("mlflow_s"):
            tracking.log_config(OmegaConf.to_container(cfg, resolve=True))
        runs, per_seed = [], []
        if len(seeds) == 1:
            result, seed_metrics = train_one(seeds[0])
            runs.append(result), per_seed.append(seed_metrics)
        elif check_backend(cfg.train) == "fast":
            # one ensemble for all seeds; each seed's curves go to its own child run (by id: the runs are not
            # active while the ensemble trains)
            child_ids = []
            with stage.timed("mlflow_s"):
                for seed in seeds:
                    with tracking.stage_run(context, "train", (actuator_set, f"seed{seed}"),
                                            actuator_set=actuator_set, tags={"seed": str(seed)}) as child:
                        child_ids.append(child.info.run_id)
            with tracking.buffered_metrics(child_ids) as curves:
                trained = train_policies(settings, models, actuator_set, seeds, curves,
                                         check_models=check_models, identified_path=identified_actuators_path(cfg),
                                         gate_plant=gate_plant, report_no_pass=False,
                                         gate_workers=gate_workers())
            for seed, rid, run in zip(seeds, child_ids, trained):
                result, seed_metrics = evaluate_seed(seed, run)
                with stage.timed("mlflow_s"):
                    tracking.mlflow.log_metrics(_numeric(seed_metrics), run_id=rid)
                    _log_selection(tracking.mlflow.MlflowClient(), run.selection, run_id=rid)
                runs.append(result), per_seed.append(seed_metrics)
        else:
            for seed in seeds:   # one child run per seed, trained one after the other
                with tracking.stage_run(context, "train", (actuator_set, f"seed{seed}"), actuator_set=actuator_set,
                                        tags={"seed": str(seed)}):
                    result, seed_metrics = train_one(seed)
                    tracking.mlflow.log_metrics(_numeric(seed_metrics))
                runs.append(result), per_seed.append(seed_metrics)
        walls = [r[0].train_wall_s for r in runs]
        # an ensemble trains all seeds in one go: each seed reports the value of the whole ensemble (wall time,
        # updates, gate workers); seeds trained one after the other add up
        ensemble = getattr(runs[0][0], "ensemble_size", 1) > 1

        def stage_total(attribute: str) -> float:
            values = [getattr(r[0], attribute) for r in runs]
            return values[0] if ensemble else sum(values)

        train_wall = stage_total("train_wall_s")
        # the split issue 24 profiles: the checkpoints' gate evaluations (all seeds) inside the training loop
        gates_wall = sum(r[0].checkpoint_wall_s for r in runs)
        # and, of the learning, the fast ensemble's gradient updates (the rest: collection and monitoring)
        update_wall = stage_total("update_wall_s")
        # the gate workers' first compilation (a new machine, a changed kernel): not in this process's compile_s
        worker_compile = stage_total("gate_worker_compile_s")
        stage.record(train_wall_s=round(train_wall, 3), checkpoint_gates_wall_s=round(gates_wall, 3),
                     learning_wall_s=round(train_wall - gates_wall, 3), learning_update_wall_s=round(update_wall, 3),
                     gate_worker_compile_s=round(worker_compile, 3),
                     **{f"train_wall_s_seed{sd}": round(w, 3) for sd, w in zip(seeds, walls) if len(seeds) > 1})

        index, reason = exported_seed(per_seed, seed_settings)
        run, numpy_actor, harmonic, chirp = runs[index]
        if len(seeds) > 1 and selection.mode == "gates":
            # only the exported seed's selection decides: a seed without a passing checkpoint is a statistic
            for seed, (other, *_) in zip(seeds, runs):
                if other is not run and other.selection.get("selected_passes_gates") is False:
                    log.info("seed %d (not exported): %s", seed, gates_not_passed_message(other.selection))
            if run.selection.get("selected_passes_gates") is False:
                report_gates_not_passed(run.selection, selection.on_no_pass,
                                        prefix=f"no seed of {len(seeds)} has a passing checkpoint; seed {seeds[index]}: ")
        log.info("exporting seed %d of %s (%s)", seeds[index], actuator_set, reason)
        with stage.timed("export_s"):
            numpy_actor.save(out_dir / "actor_numpy.npz")
            save_onnx(numpy_actor, out_dir / "actor.onnx")
            c_files = save_c(numpy_actor, out_dir / "c", c_export_name(actuator_set))
            save_sb3_model(run.model, out_dir / "sac_model.zip")
            write_json(out_dir / "training_history.json", {
                "seeds": seeds, "exported_seed": seeds[index], "episodes": run.history,
                "checkpoints": [_checkpoint_record(c) for c in run.checkpoints],
                "per_seed": [{"seed": sd, "metrics": m,
                              "checkpoints": [_checkpoint_record(c) for c in r[0].checkpoints],
                              "episodes": r[0].history}
                             for sd, m, r in zip(seeds, per_seed, runs)]})

        metrics = dict(per_seed[index])
        metrics.update(actuator_set=actuator_set, env_steps=run.env_steps, gradient_updates=run.gradient_updates,
                       episodes=run.episodes, complete_episodes=run.complete_episodes,
                       n_envs=schedule_from_config(cfg.train).n_envs)
        metrics["seeds"] = {"count": len(seeds), "exported_seed": seeds[index], "export_rule": seed_settings.export,
                            "export_reason": reason,
                            "passing_gates": sum(m.get("selected_passes_gates") is True for m in per_seed),
                            **seeds_summary(per_seed, _seed_keys(per_seed, reference_hz), seed_settings)}
        write_metrics(stage, metrics_file, metrics)

        title = f"SAC GLA, {actuator_set}"
        with stage.timed("figures_s"):
            figures = [plot_training_statistics({sd: r[0].history for sd, r in zip(seeds, runs)}, seeds[index],
                                                plot_dir / "training_statistics.png", title),
                       plot_state_trajectories(run.checkpoints, plot_dir / "state_trajectories.png", title),
                       plot_attenuation(chirp, harmonic, plot_dir / "wrbm_attenuation.png", title)]

        # the run's record: selection tags, metrics, policy artifacts, the registered model, figures, config
        with stage.timed("mlflow_s"):
            _log_selection(tracking.mlflow, run.selection)
            tracking.mlflow.set_tags({"exported_seed": str(seeds[index]), "seed_export_reason": reason})
            tracking.mlflow.log_metrics(_numeric(metrics))
            tracking.mlflow.log_metrics({f"seeds.{k}.{stat}": float(v) for k, block in metrics["seeds"].items()
                                         if isinstance(block, dict) for stat, v in block.items() if np.isfinite(v)})
            tracking.mlflow.log_metric("train_wall_s", float(train_wall))
            for path in [out_dir / "sac_model.zip", out_dir / "actor.onnx", out_dir / "actor_numpy.npz"]:
                tracking.mlflow.log_artifact(str(path), artifact_path="policy")
            for path in c_files:
                tracking.mlflow.log_artifact(str(path), artifact_path="policy/c")
            log.info("logging the run and registering the policy as MLflow model gla-%s", actuator_set)
            run_tags = tracking.mlflow.get_run(mlrun.info.run_id).data.tags
            info = log_policy_model(numpy_actor, out_dir / "actor.onnx", actuator_set,
                                    tags={k: v for k, v in run_tags.items()
                                          if k in ("config_hash", "seed", "dvc.exp.name", "dvc.exp.baseline_rev")})
            alias = registry.tag_and_alias(registered_model_name(actuator_set), info.registered_model_version,
                                           run_tags, gates_passed=run.selection.get("selected_passes_gates"),
                                           run_id=mlrun.info.run_id, root=tracking.project_root())
            log.info("registered gla-%s version %s%s", actuator_set, info.registered_model_version,
                     f" as @{alias}" if alias else " (no alias: see its tag gla.alias_reason)")
            for path in figures:
                tracking.mlflow.log_artifact(str(path), artifact_path="figures")
            if params_file is not None and Path(params_file).exists():
                tracking.mlflow.log_artifact(str(params_file), artifact_path="config")
    return {**metrics, "train_wall_s": train_wall}


def _numeric(metrics: dict) -> dict:
    return {k: float(v) for k, v in metrics.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)}


def _checkpoint_record(checkpoint: dict) -> dict:
    """The JSON-able part of a checkpoint: its scalars and the list of gates it missed."""
    record = {k: v for k, v in checkpoint.items() if np.isscalar(v)}
    if "gates_missed" in checkpoint:
        record["gates_missed"] = list(checkpoint["gates_missed"])
    return record


def _log_selection(mlflow, selection: dict, run_id: str | None = None) -> None:
    """Why this policy: the selection rule, its reason and the gates missed, as tags of the active run (or,
    with ``mlflow`` an ``MlflowClient``, of run ``run_id``)."""
    tags = {"policy_selection": str(selection.get("policy_selection"))}
    if "selection_reason" in selection:
        tags["selection_reason"] = selection["selection_reason"]
        tags["selected_gates_missed"] = "; ".join(selection.get("selected_gates_missed", [])) or "none"
    if run_id is None:
        mlflow.set_tags(tags)
    else:
        for key, value in tags.items():
            mlflow.set_tag(run_id, key, value)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("actuator_set", nargs="?", help="key of train.actuator_sets (default train.actuator_set)")
    args = parser.parse_args(argv)

    def body() -> dict:
        cfg = load_params()
        actuator_set = args.actuator_set or str(cfg.train.actuator_set)
        if actuator_set in cfg.train.by_set:
            from omegaconf import OmegaConf

            from pipeline.control.tracking import flatten

            # the set's recipe wins over the same keys of train: say so (override them under train.by_set.<set>)
            logger(f"train@{actuator_set}").info(
                "%s's own recipe (train.by_set.%s): %s", actuator_set, actuator_set,
                ", ".join(f"{k}={v}" for k, v in flatten(OmegaConf.to_container(cfg.train.by_set[actuator_set]))))
        cfg = config_for_actuator_set(cfg, actuator_set)      # the set's recipe (train.by_set)
        return run_stage(cfg, actuator_set, load_training_models(cfg))

    name = f"train@{args.actuator_set}" if args.actuator_set else "train"
    metrics = stage_main(name, body)
    reduction = keys.wrbm_reduction(metrics["reference_frequency_hz"])
    logger(name).info("done in %.0f s: WRBM reduction %.1f %% (all numbers: metrics/summaries/train_*.json)",
                      metrics.get("train_wall_s", float("nan")), metrics.get(reduction, float("nan")))


if __name__ == "__main__":
    main()
