"""Wall time of the deployment-gate quantities of one policy (prints JSON): the cost every checkpoint of a
training with ``train.policy_selection: gates`` pays, split by verification scenario.

    python benchmarks/bench_gates.py [--repeats 3]

A scaled static gain (the ``static_gain`` baseline ``nominal`` times 0.2) stands in for a policy (the gates
run the same scenarios for any controller). The first call pays the policy-independent work (the plant's
frequency responses, cached per model object by :func:`pipeline.sim.stability.plant_responses`); the later
calls are what each further checkpoint costs. Quote medians: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from threadpoolctl import threadpool_limits

from pipeline.config import REPO_ROOT, compose_config
from pipeline.control.baselines.design import design_static_gains, settings_from_config
from pipeline.control.gates import gate_quantities
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.model.responses import reference_frequency
from pipeline.sim.controllers import StaticGainController
from pipeline.sim.implementation import verification_plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    threadpool_limits(1)
    cfg = compose_config(["baselines.static_gain.variants={nominal: {design_airspeeds_ms: [30.0, 40.0, 50.0], "
                          "input_gain_factors: [1.0]}}"])
    models = {float(u): load_ase_model(model_path(REPO_ROOT / cfg.paths.models, float(u)))
              for u in cfg.flow.airspeeds_ms}
    plant = verification_plant(cfg, REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file))
    nominal = float(cfg.flow.airspeed_ms)
    reference_hz = reference_frequency(models[nominal], cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)
    settings = settings_from_config(cfg.baselines, cfg.gust, nominal, reference_hz)
    design = next(b for b in design_static_gains(settings, models) if b.actuator_set == "flap4")
    K = design.controller
    policy = StaticGainController(0.2 * K.gain, K.observation_names, K.command_names, K.dt, K.command_limit)
    walls = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        gate_quantities(policy, models, plant, cfg, "flap4")
        walls.append(time.perf_counter() - start)
    print(json.dumps({"first_call_s": walls[0], "later_calls_median_s": statistics.median(walls[1:] or walls),
                      "later_calls_s": walls[1:]}))


if __name__ == "__main__":
    main()
