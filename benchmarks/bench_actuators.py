"""Speed of the actuator blocks and of the rig + identify stages (medians, printed as JSON).

    python benchmarks/bench_actuators.py [--repeats 5] [--smoke]

- ``bank_step_us_*``: one ActuatorBank.step with every element on, (n_runs, n_flaps) = (1, 4) and (16, 4);
- ``sensor_step_us``: one SensorBank.step (delay + noise), 4 sensors;
- ``closed_loop_55s_s``: 55,000 bank (Flap 4) + sensor steps: the blocks' share of a 55 s verification run;
- ``rig_simulation_s`` / ``identification_s``: the synthetic campaign and the identification of all flaps,
  in memory (the stages add file writing and figures on top).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from pipeline.sim.actuators import ActuatorBank, ActuatorParams
from pipeline.sim.sensors import SensorBank
from pipeline.actuators.identification import identify_flap
from pipeline.actuators.rig import simulate_campaign
from pipeline.config import load_params


def median_time(function, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def bank_step_us(params: ActuatorParams, n_runs: int, n_flaps: int, repeats: int) -> float:
    bank = ActuatorBank(params, 1e-3, n_runs, n_flaps)
    commands = np.random.default_rng(0).normal(0, 0.1, (5000, n_runs, n_flaps))

    def loop():
        for c in commands:
            bank.step(c)

    return median_time(loop, repeats) / commands.shape[0] * 1e6


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it)")
    args = parser.parse_args()
    if args.smoke:
        args.repeats = 1
    closed_loop_steps = 2_000 if args.smoke else 55_000
    cfg = load_params()
    params = ActuatorParams.from_config(cfg.actuators)
    sensors = SensorBank(0.003, 1.0, 1e-3, 1, 4, rng=0)
    values = np.zeros((1, 4))
    bank = ActuatorBank(ActuatorParams.from_config(cfg.actuators, flaps=["flap4"]), 1e-3, 1, 1)
    flap_cmd = np.zeros((1, 1))

    def closed_loop():
        for _ in range(closed_loop_steps):
            bank.step(flap_cmd)
            sensors.step(values)

    def sensor_loop():
        for _ in range(5000):
            sensors.step(values)

    records = simulate_campaign(cfg.actuators, cfg.rig, list(cfg.actuators.flaps))
    result = {
        "bank_step_us_1x4": bank_step_us(params, 1, 4, args.repeats),
        "bank_step_us_16x4": bank_step_us(params, 16, 4, args.repeats),
        "sensor_step_us": median_time(sensor_loop, args.repeats) / 5000 * 1e6,
        "closed_loop_55s_s": median_time(closed_loop, max(1, args.repeats // 2)) * 55_000 / closed_loop_steps,
        "rig_simulation_s": median_time(
            lambda: simulate_campaign(cfg.actuators, cfg.rig, list(cfg.actuators.flaps)), args.repeats),
        "identification_s": median_time(lambda: [identify_flap(r, cfg.identify) for r in records], args.repeats),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
