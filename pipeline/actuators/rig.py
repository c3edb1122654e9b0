"""Stage ``rig``: a synthetic actuator ground-test campaign, one rig-data file per flap.

    python -m pipeline.actuators.rig

Reads ``params.yaml`` (groups ``actuators`` for the nominal Table 1 values, ``rig`` for spreads, sensors and test
definitions) and writes ``<paths.rig>/<flap>.nc`` in the rig-data format of :mod:`pipeline.actuators.rig_format`
with ``source = synthetic`` and the true parameters as ``truth_*`` attributes, and ``<paths.metrics>/rig.json``
(what was recorded), all together (:class:`~pipeline.io.stage.Stage`; wall time in
``<paths.metrics>/timings/rig.json``). Real rig data replaces these files.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipeline.sim.actuator_records import simulate_actuators
from pipeline.sim.actuators import ActuatorParams
from pipeline.sim.sensors import quantise
from pipeline.actuators.rig_format import RigRecord, RigTest, write_rig_record
from pipeline.actuators.rig_tests import TEST_TYPES, TestCommand, all_test_commands
from pipeline.config import config_hash, load_settings
from pipeline.io.headline import summary_file, write_metrics
from pipeline.io.stage import Stage, stage_main
from pipeline.progress import logger
from pipeline.settings import ActuatorsConfig, RigConfig, RootConfig
from pipeline.settings.actuators import RigSensorsConfig, TruthSpreadConfig
from pipeline.settings.chain import CHAIN, element


RIG_DRAW_ORDER = ("dead_time_s", *(e.param for e in CHAIN if e.param != "dead_time_s"))
"""The order the elements' true values are drawn from the rig's random stream: the table's, except that the
dead time goes first (as it did before the table, so that the committed rig data are what they were)."""


def sample_true_parameters(actuators_cfg: ActuatorsConfig, spread_cfg: TruthSpreadConfig, n_flaps: int,
                           sample_rate_hz: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Per-flap "true" parameters (SI, shape ``(n_flaps,)``): nominal values with uniform random spreads, one per
    element of the chain's table (its ``truth_spread``: ``relative`` multiplies the nominal value by
    ``1 + U(-w, w)``, ``absolute`` adds ``U(-w, w)`` in the config's unit), then the Hall-sensor gain.

    An element whose spread is 0 draws nothing (its truth is the nominal value), so a new element leaves the
    stream -- and the other true values and the noise -- as they were. The dead time is rounded to whole rig
    samples, so the stored truth is exactly what the simulation realises.
    """

    def spread(width: float) -> np.ndarray:
        return rng.uniform(-width, width, n_flaps) if width > 0 else np.zeros(n_flaps)

    truth = {}
    for e in (element(param) for param in RIG_DRAW_ORDER):
        width = float(getattr(spread_cfg, e.truth_spread.key))
        if e.truth_spread.kind == "relative":
            truth[e.param] = e.nominal_si(actuators_cfg) * (1.0 + spread(width))
        else:  # absolute, in the config's unit
            truth[e.param] = (e.nominal_value(actuators_cfg) + spread(width)) * e.to_si
    truth["dead_time_s"] = np.rint(truth["dead_time_s"] * sample_rate_hz) / sample_rate_hz
    truth = {e.param: truth[e.param] for e in CHAIN}   # the table's order
    truth["hall_gain"] = 1.0 + spread(spread_cfg.hall_gain_rel)
    return truth


def measure(deflection: np.ndarray, truth: dict[str, np.ndarray], sensors_cfg: RigSensorsConfig,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Laser and Hall readings ``(n_t, n_flaps)`` [rad] of true deflections ``(n_t, n_flaps)``."""
    factor = float(sensors_cfg.noise_factor)
    laser = deflection + rng.normal(0.0, factor * math.radians(sensors_cfg.laser_noise_deg), deflection.shape)
    hall_true = truth["hall_gain"] * deflection
    hall_noisy = hall_true + rng.normal(0.0, factor * math.radians(sensors_cfg.hall_noise_deg), deflection.shape)
    return laser, quantise(hall_noisy, math.radians(sensors_cfg.hall_resolution_deg))


def simulate_campaign(actuators_cfg: ActuatorsConfig, rig_cfg: RigConfig, flaps: list[str]) -> list[RigRecord]:
    """Simulate every test on every flap; returns one :class:`RigRecord` per flap (nothing written)."""
    fs = float(rig_cfg.sample_rate_hz)
    rng = np.random.default_rng(int(rig_cfg.seed))
    truth = sample_true_parameters(actuators_cfg, rig_cfg.truth_spread, len(flaps), fs, rng)
    params = ActuatorParams(**{key: value for key, value in truth.items() if key != "hall_gain"}, flaps=tuple(flaps))
    commands: dict[str, TestCommand] = all_test_commands(rig_cfg)
    per_test = {}
    for name in TEST_TYPES:
        command = commands[name].command
        stacked = np.repeat(command[:, None], len(flaps), axis=1)
        deflection = simulate_actuators(stacked, params, 1.0 / fs)  # all flaps at once, whole signal
        per_test[name] = (command, *measure(deflection, truth, rig_cfg.sensors, rng))
    records = []
    for i, flap in enumerate(flaps):
        tests = {}
        for name in TEST_TYPES:
            command, laser, hall = per_test[name]
            tests[name] = RigTest(name, np.arange(command.size) / fs, command, laser[:, i], hall[:, i],
                                  dict(commands[name].attrs), commands[name].dwells)
        records.append(RigRecord(flap=flap, source="synthetic", sample_rate_hz=fs, tests=tests,
                                 truth={key: float(value[i]) for key, value in truth.items()}))
    return records


def run(cfg: RootConfig) -> list[Path]:
    """Run the stage for the typed settings (or the composed DictConfig); returns the rig-data files written."""
    metrics_dir = Path(cfg.paths.metrics)
    with Stage("rig", dirs=[cfg.paths.rig], files=[metrics_dir / "rig.json", summary_file(metrics_dir / "rig.json")],
               timings_dir=metrics_dir / "timings") as stage:
        records = simulate_campaign(cfg.actuators, cfg.rig, list(cfg.actuators.flaps))
        provenance = {"config_hash": config_hash({"actuators": cfg.actuators, "rig": cfg.rig}),
                      "created_by": "pipeline.actuators.rig"}
        written = []
        for record in records:
            record.attrs = provenance
            written.append(Path(cfg.paths.rig) / f"{record.flap}.nc")
            write_rig_record(record, stage.out(written[-1]))
        first = records[0].tests
        write_metrics(stage, metrics_dir / "rig.json", {
            "flaps": [record.flap for record in records], "tests": list(first),
            "samples_per_flap": int(sum(test.time.size for test in first.values())),
            "sample_rate_hz": float(records[0].sample_rate_hz)})
    logger("rig").info("wrote %d rig records to %s", len(written), cfg.paths.rig)
    return written


def main() -> None:
    stage_main("rig", lambda: run(load_settings()))


if __name__ == "__main__":
    main()
