"""Stage ``demonstrator``: the wing definition in ``conf/wing`` -> raw model matrices (``.mat``).

This is what a VarLoads or Nastran user would export for their own wing. The stage writes only its own path,
``paths.demonstrator_matrices`` (and ``metrics/demonstrator.json``), never ``paths.raw_matrices`` when that is a
user's file: with real matrices set ``model.source=file`` and ``paths.raw_matrices=<your file>``
(docs/formats/raw_matrices.md), and ``dvc.yaml`` no longer has this stage.

    python -m pipeline.model.demonstrator
"""

from __future__ import annotations

import logging
import time

from pathlib import Path

from pipeline.config import config_hash, load_params
from pipeline.io.raw_matrices import save_raw_matrices
from pipeline.io.headline import summary_file, write_metrics
from pipeline.io.stage import Stage, stage_main
from pipeline.io.errors import ConfigError
from pipeline.model.inputs import demonstrator_path, model_source
from pipeline.model.raw_matrices import raw_matrices
from pipeline.model.wing import wing_from_config
from pipeline.settings import ModelConfig, PathsConfig, group

log = logging.getLogger("demonstrator")


def build_raw_matrices(cfg) -> Path:
    """Raw matrices of the wing in ``cfg.wing`` -> ``cfg.paths.demonstrator_matrices`` and
    ``<cfg.paths.metrics>/demonstrator.json``, written together (:class:`~pipeline.io.stage.Stage`; wall time in
    ``<cfg.paths.metrics>/timings/demonstrator.json``); returns the matrices file.

    Refused (before anything is computed) with ``model.source=file``: the model stages then read the user's
    file, and building the demonstrator would only be mistaken for it.
    """
    model, paths = group(cfg.model, ModelConfig, "model"), group(cfg.paths, PathsConfig, "paths")
    if model_source(model) != "demonstrator":
        raise ConfigError("model.source", "source",
                          "'demonstrator' to build the demonstrator's matrices (with 'file' the model stages read "
                          f"your file {cfg.paths.raw_matrices} and this stage is not part of dvc.yaml)",
                          repr(model_source(model)))
    target = demonstrator_path(paths)
    metrics_dir = Path(cfg.paths.metrics)
    with Stage("demonstrator", files=[target, metrics_dir / "demonstrator.json",
                                      summary_file(metrics_dir / "demonstrator.json")],
               timings_dir=metrics_dir / "timings") as stage:
        _build(cfg, stage, target)
    return target


def _build(cfg, stage: Stage, target: Path) -> None:
    wing = wing_from_config(cfg.wing)
    start = time.perf_counter()

    def progress(done: int, total: int) -> None:
        elapsed = time.perf_counter() - start
        log.info("DLM %d/%d reduced frequencies, %.1f s elapsed, ETA %.1f s", done, total, elapsed,
                 elapsed / done * (total - done))

    matrices = raw_matrices(wing, float(cfg.flow.mach), progress)
    meta = {"wing": wing.name, "source": "synthetic demonstrator (pipeline.model.demonstrator)",
            "config_hash": config_hash(cfg.wing), "flaps": "flap1 flap2 flap3 flap4",
            "sensors": " ".join(s.name for s in wing.sensors)}
    save_raw_matrices(matrices, stage.out(target), meta)
    write_metrics(stage, Path(cfg.paths.metrics) / "demonstrator.json", {
        "n_panels": int(len(matrices["xj"])), "n_structural_dofs": int(matrices["Mgg"].shape[0]),
        "n_modes": wing.n_modes, "n_reduced_frequencies": int(len(wing.reduced_frequencies))})
    log.info("wrote %s (%d modes, %d panels, %d reduced frequencies) in %.1f s", target,
             wing.n_modes, len(matrices["xj"]), len(wing.reduced_frequencies), time.perf_counter() - start)


def main() -> None:
    stage_main("demonstrator", lambda: build_raw_matrices(load_params()))


if __name__ == "__main__":
    main()
