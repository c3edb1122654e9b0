"""Stage ``demonstrator``: the wing definition in ``conf/wing`` -> raw model matrices (``.mat``).

This is what a VarLoads or Nastran user would export for their own wing; with real matrices, skip this stage
and point ``paths.raw_matrices`` at the file (format: docs/formats/raw_matrices.md).

    python -m pipeline.model.demonstrator
"""

from __future__ import annotations

import logging
import time

from pathlib import Path

from pipeline.config import config_hash, load_params
from pipeline.io.atomic import write_json
from pipeline.io.raw_matrices import save_raw_matrices
from pipeline.io.stage import Stage, stage_main
from pipeline.model.raw_matrices import raw_matrices
from pipeline.model.wing import wing_from_config

log = logging.getLogger("demonstrator")


def build_raw_matrices(cfg) -> Path:
    """Raw matrices of the wing in ``cfg.wing`` -> ``cfg.paths.raw_matrices`` and
    ``<cfg.paths.metrics>/demonstrator.json`` (wall time: ``<cfg.paths.metrics>/timings/demonstrator.json``),
    written together (:class:`~pipeline.io.stage.Stage`); returns the matrices file."""
    metrics_dir = Path(cfg.paths.metrics)
    with Stage("demonstrator", files=[cfg.paths.raw_matrices, metrics_dir / "demonstrator.json"],
               timings_dir=metrics_dir / "timings") as stage:
        _build(cfg, stage)
    return Path(cfg.paths.raw_matrices)


def _build(cfg, stage: Stage) -> None:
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
    save_raw_matrices(matrices, stage.out(cfg.paths.raw_matrices), meta)
    write_json(stage.out(Path(cfg.paths.metrics) / "demonstrator.json"), {
        "n_panels": int(len(matrices["xj"])), "n_structural_dofs": int(matrices["Mgg"].shape[0]),
        "n_modes": wing.n_modes, "n_reduced_frequencies": int(len(wing.reduced_frequencies))})
    log.info("wrote %s (%d modes, %d panels, %d reduced frequencies) in %.1f s", cfg.paths.raw_matrices,
             wing.n_modes, len(matrices["xj"]), len(wing.reduced_frequencies), time.perf_counter() - start)


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    stage_main("demonstrator", lambda: build_raw_matrices(load_params()))


if __name__ == "__main__":
    main()
