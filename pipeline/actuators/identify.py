"""Stage ``identify``: rig data -> identified actuator model per flap.

    python -m pipeline.actuators.identify

Reads ``<paths.rig>/<flap>.nc`` for every flap in ``actuators.flaps`` (synthetic or measured, rig-data format
of :mod:`pipeline.actuators.rig_format`) and writes

- ``<paths.actuators>/identified.json``: the parameters verification reads
  (``pipeline.sim.identified_file.read_identified_params``);
- ``<paths.actuators>/fits.nc``: measured vs. fitted curves, groups ``<flap>/<test>``;
- ``<paths.metrics>/actuators.json``: identified values, and for synthetic data true values and errors;
- ``<paths.plots>/identify/<flap>.png``: one Fig. 2-style figure per flap.

Every file is read and identified before anything is written, and the outputs appear together
(:class:`~pipeline.io.stage.Stage`), so bad rig data leaves all outputs untouched. Wall time:
``<paths.metrics>/timings/identify.json``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pipeline.actuators.identification import FlapIdentification, identify_flap
from pipeline.sim.identified_file import write_identified_params
from pipeline.actuators.identify_outputs import accuracy_metrics, fit_datasets, plot_identification, write_fits
from pipeline.actuators.rig_format import RigRecord, read_rig_record
from pipeline.config import config_hash, load_settings
from pipeline.io.headline import summary_file, write_metrics
from pipeline.io.stage import Stage, stage_main
from pipeline.io.errors import InputError
from pipeline.settings import IdentifyConfig, RootConfig
from pipeline.settings.chain import CHAIN


def identify_campaign(rig_dir: str | Path, flaps: list[str], identify_cfg: IdentifyConfig
                      ) -> list[tuple[RigRecord, FlapIdentification]]:
    """Read and identify every flap's rig file (nothing is written).

    ``<flap>.nc`` must say it holds that flap: a file whose ``flap`` attribute names another flap is an error
    naming both (it would otherwise replace the other flap's identification and drop its own).
    """
    results = []
    seen: dict[tuple[str, str, bytes], Path] = {}
    for flap in flaps:
        path = Path(rig_dir) / f"{flap}.nc"
        record = read_rig_record(path)
        if record.flap != flap:
            raise InputError(path, "attribute flap",
                             f"'{flap}' (the file name says {flap}; rename the file or correct the attribute)",
                             repr(record.flap))
        _check_not_a_copy(record, seen)
        result = identify_flap(record, identify_cfg)
        check_physical_bounds(path, result.params, identify_cfg.bounds)
        results.append((record, result))
    return results


def _check_not_a_copy(record: RigRecord, seen: dict[tuple[str, str, bytes], Path]) -> None:
    """Two flaps' records with bit-identical measured samples of a test are one record filed twice (two sensors
    never give the same noise): refused, naming both files."""
    import hashlib

    for test_name, test in record.tests.items():
        for signal in ("laser", "hall"):
            key = (test_name, signal, hashlib.sha256(getattr(test, signal).tobytes()).digest())
            if key in seen:
                raise InputError(record.path, f"{test_name}/{signal}", "the samples of this flap's own test",
                                 f"a copy of the same samples in {seen[key]}")
            seen[key] = record.path


def check_physical_bounds(path: Path, params: dict[str, float], bounds) -> None:
    """Raise :class:`InputError` naming ``path`` and the parameter when an identified value (SI: rad, rad/s, s)
    lies outside ``identify.bounds`` (:class:`~pipeline.settings.actuators.PhysicalBoundsConfig`, one range per
    element of the chain's table, in its config unit)."""
    for e in CHAIN:
        low, high = getattr(bounds, e.label)
        shown = float(params[e.param]) * e.from_si
        if not (math.isfinite(shown) and low <= shown <= high):
            raise InputError(path, f"identified {e.label}",
                             f"a value in [{low:g}, {high:g}] (identify.bounds.{e.label}: a real flap actuator; "
                             "clipped or mislabelled rig data give values outside)", f"{shown:.4g}")


def campaign_source(records: list[RigRecord]) -> str:
    sources = sorted({record.source for record in records})
    return sources[0] if len(sources) == 1 else "mixed"


def run(cfg: RootConfig) -> dict[str, Any]:
    """Run the stage for the typed settings (or the composed DictConfig); returns the metrics it wrote."""
    metrics_dir = Path(cfg.paths.metrics)
    plots = Path(cfg.paths.plots) / "identify"
    with Stage("identify", dirs=[cfg.paths.actuators, plots],
               files=[metrics_dir / "actuators.json", summary_file(metrics_dir / "actuators.json")],
               timings_dir=metrics_dir / "timings") as stage:
        metrics = _run(cfg, stage, plots, metrics_dir / "actuators.json")
    for flap, entry in metrics.items():
        summary = ", ".join(f"{label} {value['identified']:.5g}" for label, value in entry.items()
                            if isinstance(value, dict))
        print(f"{flap}: {summary}")
    return metrics


def _run(cfg: RootConfig, stage: Stage, plots: Path, metrics_file: Path) -> dict[str, Any]:
    flaps = list(cfg.actuators.flaps)
    results = identify_campaign(cfg.paths.rig, flaps, cfg.identify)
    records = [record for record, _ in results]
    source = campaign_source(records)
    provenance = {"source": source, "config_hash": config_hash({"identify": cfg.identify}),
                  "created_by": "pipeline.actuators.identify",
                  "rig_files": {record.flap: str(record.path) for record in records}}
    sensor = str(cfg.identify.deflection_sensor)
    fits = {record.flap: fit_datasets(record, result, sensor) for record, result in results}
    metrics = {record.flap: accuracy_metrics(result, record.truth, cfg.identify.acceptance)
               for record, result in results}
    out_dir = stage.out(cfg.paths.actuators)
    write_identified_params(out_dir / "identified.json",
                            {result.flap: dict(result.params, **result.diagnostics) for _, result in results},
                            source=source, extra={"provenance": provenance})
    write_fits(out_dir / "fits.nc", fits, {key: str(value) for key, value in provenance.items()})
    write_metrics(stage, metrics_file, {"source": source, "flaps": metrics})
    for record, result in results:
        plot_identification(record, result, fits[record.flap], stage.out(plots) / f"{record.flap}.png")
    return metrics


def main() -> None:
    stage_main("identify", lambda: run(load_settings()))


if __name__ == "__main__":
    main()
