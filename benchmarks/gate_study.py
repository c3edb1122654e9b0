"""Train one policy variant for one seed and record the deployment-gate quantities of every checkpoint (JSON).

    python benchmarks/gate_study.py --name caps --seed 0 --out study/caps_s0.json -- train.sac.episodes=25 ...
    python benchmarks/gate_study.py --name robust --seeds 0 1 2 --out 'study/robust_s{seed}.json' -- train.backend=fast ...
    python benchmarks/gate_study.py --smoke    (the tiny profile, 2 episodes, after its dvc repro; then --summarise)

Everything after ``--`` is a Hydra override of ``conf/``. The selection is forced to ``gates`` with
``on_no_pass: warn`` so that the run never fails; the JSON holds, per checkpoint, the gate quantities on the
verification plant (identified actuators, sensor noise; :mod:`pipeline.control.gates`) and the gates missed,
the selection, the linear training metrics of the exported actor and the wall times. The per-variant tables of
docs/training.md are medians of these files (``--summarise study/*.json``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, compose_config, training_settings
from pipeline.control.evaluation import training_metrics
from pipeline.control.export import task_actor
from pipeline.control.training import train_policies
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.settings import FlowConfig, group
from pipeline.model.responses import reference_frequency

TABLE = [("wrbm_reduction_pct_8p6hz_1gen", "red1 %"), ("wrbm_reduction_pct_8p6hz_2gen", "red2 %"),
         ("gain_margin_db_30ms", "GM30"), ("gain_margin_db_40ms", "GM40"), ("gain_margin_db_50ms", "GM50"),
         ("phase_margin_deg_30ms", "PM30"), ("phase_margin_deg_40ms", "PM40"), ("phase_margin_deg_50ms", "PM50"),
         ("calm_air_flap_std_deg_nonlinear", "calm std"), ("one_minus_cos_attenuation_db_max", "1-cos max"),
         ("rate_limit_wrbm_increase_pct", "P3 %"), ("sequential_max_switch_overshoot_pct", "P4 %"),
         ("chirp_max_attenuation_db_30ms", "att30 dB"), ("chirp_max_amplification_db_30ms", "amp30"),
         ("chirp_max_amplification_db_40ms", "amp40"), ("chirp_max_amplification_db_50ms", "amp50")]


def run(args, overrides) -> list[dict]:
    """Train the seeds ``args.seeds`` (one ensemble with ``train.backend=fast``, one after the other with
    ``sb3``) and return one record per seed."""
    seeds = args.seeds if args.seeds else [args.seed]
    cfg = compose_config(list(overrides) + [f"seed={seeds[0]}", "train.policy_selection=gates",
                                            "train.selection.on_no_pass=warn", "train.progress_every_s=120"])
    speeds = [float(v) for v in cfg.flow.airspeeds_ms]
    # every assembled airspeed: the gates check the implementation loop over the envelope grid too
    models = {u: load_ase_model(model_path(REPO_ROOT / cfg.paths.models, u))
              for u in group(cfg.flow, FlowConfig, "flow").assembled_airspeeds()}
    nominal = float(cfg.flow.airspeed_ms)
    train_models = [models[nominal]] + ([models[u] for u in speeds if u != nominal]
                                        if cfg.train.robust.randomise_airspeed else [])
    reference_hz = reference_frequency(models[nominal], cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)
    start = time.perf_counter()
    results = train_policies(training_settings(cfg), train_models, args.actuator_set, seeds, stream=sys.stderr,
                             check_models=[models[u] for u in sorted(models)],
                             identified_path=REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file))
    wall = time.perf_counter() - start
    out = []
    for seed, result in zip(seeds, results):
        task = result.task
        actor = task_actor(result.model, task)
        linear, _, _ = training_metrics(models[nominal], actor, cfg.gust, reference_hz)
        out.append({
            "name": args.name, "seed": seed, "actuator_set": args.actuator_set, "overrides": list(overrides),
            "backend": str(cfg.train.get("backend", "sb3")), "ensemble_size": getattr(result, "ensemble_size", 1),
            "train_wall_s": result.train_wall_s, "wall_s": wall, "gradient_updates": result.gradient_updates,
            "selection": {k: v for k, v in result.selection.items() if not k.startswith("selected_") or
                          k in ("selected_checkpoint", "selected_passes_gates", "selected_gates_missed")},
            "selected": {k.removeprefix("selected_"): v for k, v in result.selection.items()
                         if k.startswith("selected_") and isinstance(v, float)},
            "linear": {k: v for k, v in linear.items() if isinstance(v, (int, float))},
            "checkpoints": [{"env_steps": c["env_steps"], "gates_missed": c["gates_missed"], **c["gates"]}
                            for c in result.checkpoints]})
    return out


def _checkpoint(record: dict, which: str, gates) -> dict:
    """The gate quantities of one seed's checkpoint: the one its run exported (``selected``, chosen by the gates
    of that run's config), the ``final`` one, or (``gated``) the latest one passing ``gates`` -- the gates of the
    current ``conf/``, so that files recorded under older gates compare on the same rule (the last checkpoint
    when none passes)."""
    fixed = {"n_commands": 1.0, "reference_frequency_hz": 8.6, "nominal_airspeed_ms": 30.0}
    if which == "selected":
        return {**fixed, **record["selected"]}
    checkpoints = [{**fixed, **c} for c in record["checkpoints"]]
    if which == "gated":
        passing = [c for c in checkpoints if not gates.check(c)]
        return passing[-1] if passing else checkpoints[-1]
    return checkpoints[-1]


def summarise(paths: list[Path], which: str) -> None:
    """Median over seeds, per variant name, of the checkpoint ``which`` (:func:`_checkpoint`) of each seed;
    ``pass`` counts the seeds whose checkpoint passes the gates of the current ``conf/``
    (``train.selection.gates``)."""
    from pipeline.config import training_settings
    from pipeline.control.training import selection_settings

    settings = training_settings(compose_config(["train.policy_selection=gates"]))
    gates = selection_settings(settings.train, settings.flow).gates
    by_name: dict[str, list[dict]] = {}
    for p in paths:
        d = json.loads(p.read_text())
        q = _checkpoint(d, which, gates)
        by_name.setdefault(d["name"], []).append({**q, "train_wall_s": d["train_wall_s"],
                                                  "pass": not gates.check(q)})
    print("| variant | seeds | pass | " + " | ".join(h for _, h in TABLE) + " | train s |")
    print("|" + "---|" * (len(TABLE) + 4))
    for name, rows in by_name.items():
        def med(key):
            values = [r[key] for r in rows if r.get(key) is not None and np.isfinite(r[key])]
            return f"{statistics.median(values):.1f}" if values else "-"
        print(f"| {name} | {len(rows)} | {sum(bool(r['pass']) for r in rows)} | "
              + " | ".join(med(k) for k, _ in TABLE) + f" | {med('train_wall_s')} |")


def main() -> None:
    argv = sys.argv[1:]
    overrides = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--name", default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, nargs="*", help="several seeds (one ensemble with train.backend=fast)")
    parser.add_argument("--actuator-set", default="flap4")
    parser.add_argument("--out", type=Path, help="JSON file per seed; '{seed}' in the name is the seed")
    parser.add_argument("--summarise", nargs="*", type=Path, help="JSON files of earlier runs: print the table")
    parser.add_argument("--which", choices=("selected", "final", "gated"), default="selected",
                        help="exported checkpoint, final one, or the latest passing the current conf/ gates")
    parser.add_argument("--smoke", action="store_true",
                        help="a short run that only proves the script works (CI runs it): the tiny profile, "
                        "2 short episodes, one seed, then its summary")
    args = parser.parse_args(argv)
    if args.smoke:
        import tempfile

        overrides = ["+profile=ci", "train.sac.episodes=2", "train.sac.learning_starts=200", "train.checkpoints=1",
                     "train.seeds.count=1", *overrides]
        with tempfile.TemporaryDirectory() as folder:
            args.name, args.out = "smoke", Path(folder) / "smoke_s{seed}.json"
            for record in run(args, overrides):
                Path(str(args.out).replace("{seed}", str(record["seed"]))).write_text(
                    json.dumps(record, indent=1, default=float))
            summarise(sorted(Path(folder).glob("smoke_s*.json")), args.which)
        return
    if args.summarise:
        summarise(args.summarise, args.which)
        return
    for record in run(args, overrides):
        if args.out:
            path = Path(str(args.out).replace("{seed}", str(record["seed"])))
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(record, indent=1, default=float))
        print(json.dumps({k: record[k] for k in ("name", "seed", "train_wall_s")}
                         | {"selected_checkpoint": record["selection"].get("selected_checkpoint")}, default=float))


if __name__ == "__main__":
    main()
