"""Wall time of the deployment-gate quantities of one policy (prints JSON): the cost every checkpoint of a
training with ``train.policy_selection: gates`` pays, before and after the gates' reuse of what does not depend
on the controller (:class:`pipeline.control.gates.GateEvaluator`).

    python benchmarks/bench_gates.py [--repeats 5] [--smoke]

Per controller, ``before_s``: each call a fresh ``GateEvaluator(..., reuse=False)`` -- the configuration cut
again, every batch stepped whole, each simulation limiting BLAS on its own, no gust memo (how the gates ran
before); ``after_s``: one evaluator for all calls, as a training holds it (its first call, which fills the gust
memo, is ``after_first_call_s`` and not in the median). ``ratio`` = median before / median after (wall),
``cpu_ratio`` the same for this process's CPU time (``*_cpu_median_s``; less sensitive to the machine's load);
``identical``: the two give the same quantities bit for bit. Controllers: a scaled static gain (the
``static_gain`` baseline ``nominal`` times 0.2) and, where a finished ``dvc repro`` exported it, the committed
flap4 SAC actor (``data/policies/flap4/actor_numpy.npz``; a training's checkpoints are such actors, whose
network dominates the compiled simulations). Both paths share the plant's frequency responses (cached per
model object by :func:`pipeline.sim.stability.plant_responses`), filled by a warm-up call before any timing.
Run on the five training airspeeds where their models exist (the checkpoint gates' grid), else on the
verification ones. Quote medians and the machine's load: the machine is shared. ``--smoke``: the static gain only, one repeat,
no warm-up.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from pipeline.config import REPO_ROOT, scenario_settings
from pipeline.control.gates import GateEvaluator
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.sim.controllers import load_controller
from static_gain_setup import nominal_static_gain_setup


def timed(call) -> tuple[float, float, dict]:
    """(wall time [s], CPU time of this process [s], result) of ``call()``."""
    start, cpu = time.perf_counter(), time.process_time()
    result = call()
    return time.perf_counter() - start, time.process_time() - cpu, result


def same_quantities(a: dict, b: dict) -> bool:
    """The same keys and bit-identical values (NaN equal to NaN)."""
    return a.keys() == b.keys() and all(np.float64(a[k]).tobytes() == np.float64(b[k]).tobytes() for k in a)


def gate_models(setup) -> dict:
    """The models of every envelope airspeed that has one (the gates' grid), else the verification ones."""
    envelope = [float(u) for u in setup.cfg.flow.envelope_airspeeds_ms]
    paths = {u: model_path(REPO_ROOT / setup.cfg.paths.models, u) for u in envelope}
    if all(p.exists() for p in paths.values()):
        return {u: load_ase_model(p) for u, p in paths.items()}
    return dict(setup.models)


def measure(controller, models, setup, repeats: int, warm_up: bool = True) -> dict:
    """Before/after wall times [s] of the gate quantities of ``controller`` (see the module docstring);
    ``warm_up=False`` (the smoke run): no call before the timed ones, so the first ``before`` pays the plant
    responses."""
    def before():
        return GateEvaluator(models, setup.plant, set_name="flap4", **scenario_settings(setup.cfg), reuse=False)(controller)

    if warm_up:
        before()                               # the plant responses (shared by both paths), compilation
    evaluator = GateEvaluator(models, setup.plant, set_name="flap4", **scenario_settings(setup.cfg))
    first, _, reference = timed(lambda: evaluator(controller))
    walls, cpus, identical = {"before": [], "after": []}, {"before": [], "after": []}, True
    for _ in range(repeats):                   # interleaved, so that a change of load hits both alike
        for label, call in (("before", before), ("after", lambda: evaluator(controller))):
            wall, cpu, quantities = timed(call)
            walls[label].append(wall), cpus[label].append(cpu)
            identical &= same_quantities(quantities, reference)
    median = {label: statistics.median(values) for label, values in walls.items()}
    median_cpu = {label: statistics.median(values) for label, values in cpus.items()}
    return {"before_s": walls["before"], "after_s": walls["after"], "after_first_call_s": first,
            "before_median_s": median["before"], "after_median_s": median["after"],
            "ratio": median["before"] / median["after"],
            "before_cpu_median_s": median_cpu["before"], "after_cpu_median_s": median_cpu["after"],
            "cpu_ratio": median_cpu["before"] / median_cpu["after"], "identical": bool(identical)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it): the tiny profile, after its dvc repro")
    args = parser.parse_args()
    if args.smoke:
        args.repeats = 1
    threadpool_limits(1)
    setup = nominal_static_gain_setup(["+profile=ci"] if args.smoke else [])
    models = gate_models(setup)
    controllers = {"static_gain_x0.2": setup.scaled(0.2)}
    actor = REPO_ROOT / setup.cfg.paths.policies / "flap4" / "actor_numpy.npz"
    if actor.exists() and not args.smoke:
        controllers["sac_flap4"] = load_controller(actor)
    out = {"airspeeds_ms": sorted(models), "repeats": args.repeats, "load_average_1min": os.getloadavg()[0],
           "controllers": {name: measure(c, models, setup, args.repeats, warm_up=not args.smoke)
                           for name, c in controllers.items()}}
    print(json.dumps(out))
    if not all(m["identical"] for m in out["controllers"].values()):
        raise SystemExit("the reusing gate evaluation differs from the plain one")


if __name__ == "__main__":
    main()
