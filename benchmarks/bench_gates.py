"""Wall time of the deployment-gate quantities of one policy (prints JSON): the cost every checkpoint of a
training with ``train.policy_selection: gates`` pays, split by verification scenario.

    python benchmarks/bench_gates.py [--repeats 3] [--smoke]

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

from pipeline.control.gates import gate_quantities
from static_gain_setup import nominal_static_gain_setup


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it): the tiny profile, after its dvc repro")
    args = parser.parse_args()
    if args.smoke:
        args.repeats = 1
    threadpool_limits(1)
    setup = nominal_static_gain_setup(["+profile=ci"] if args.smoke else [])
    policy = setup.scaled(0.2)
    walls = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        gate_quantities(policy, setup.models, setup.plant, setup.cfg, "flap4")
        walls.append(time.perf_counter() - start)
    print(json.dumps({"first_call_s": walls[0], "later_calls_median_s": statistics.median(walls[1:] or walls),
                      "later_calls_s": walls[1:]}))


if __name__ == "__main__":
    main()
