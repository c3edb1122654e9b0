"""The model stages' inputs from the config: where the raw matrices come from, the flow, the RFA lag poles.

``model.source`` chooses the raw matrices explicitly:

- ``demonstrator`` (default): the ``demonstrator`` stage builds them from ``conf/wing`` and writes them to its
  own path ``paths.demonstrator_matrices``; ``paths.raw_matrices`` must be that path (it is, by default).
- ``file``: your own file at ``paths.raw_matrices`` (docs/formats/raw_matrices.md). ``dvc.yaml`` then has no
  ``demonstrator`` stage (its ``foreach`` list ``model.demonstrator_runs`` is empty), and nothing writes to
  ``paths.raw_matrices``: a user's input is never a stage's output.

Every inconsistency is a :class:`ConfigError` naming the key, raised before anything is computed or written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from pipeline.io.errors import ConfigError

SOURCES = ("demonstrator", "file")


def model_source(cfg) -> str:
    """``model.source`` of a composed config, checked."""
    source = cfg.model.get("source", "demonstrator")
    if source not in SOURCES:
        raise ConfigError("model.source", "source", f"one of {SOURCES}", repr(source))
    return str(source)


def demonstrator_path(cfg) -> Path:
    """Where the demonstrator stage writes its raw matrices (and nothing else): ``paths.demonstrator_matrices``."""
    path = cfg.paths.get("demonstrator_matrices")
    if not isinstance(path, str) or not path:
        raise ConfigError("paths.demonstrator_matrices", "demonstrator_matrices", "a file path", repr(path))
    return Path(path)


def raw_matrices_path(cfg) -> Path:
    """The raw-matrix file the model stages read, after checking it agrees with ``model.source``."""
    source = model_source(cfg)
    own = demonstrator_path(cfg)
    path = cfg.paths.get("raw_matrices")
    if not isinstance(path, str) or not path:
        raise ConfigError("paths.raw_matrices", "raw_matrices", "a file path", repr(path))
    same = _same_file(Path(path), own)
    if source == "demonstrator" and not same:
        raise ConfigError("paths.raw_matrices", "raw_matrices",
                          f"the demonstrator's output {own} while model.source = demonstrator "
                          f"(to use your own file, set model.source=file)", repr(path))
    if source == "file" and same:
        raise ConfigError("paths.raw_matrices", "raw_matrices",
                          f"your own matrices file with model.source = file, not the demonstrator's output {own} "
                          f"(copy it elsewhere, e.g. data/raw/mywing.mat)", repr(path))
    return Path(path)


def _same_file(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def check_flow(flow: Mapping) -> tuple[list[float], float]:
    """``flow.airspeeds_ms`` (positive, distinct, containing ``flow.airspeed_ms``) and a positive
    ``flow.air_density_kgm3``; returns ``(airspeeds [m/s], density [kg/m^3])``."""
    airspeeds = flow.get("airspeeds_ms")
    if airspeeds is None or isinstance(airspeeds, (str, bytes)) or not hasattr(airspeeds, "__len__") \
            or len(airspeeds) == 0:
        raise ConfigError("flow.airspeeds_ms", "airspeeds_ms", "a non-empty list of airspeeds [m/s]",
                          repr(airspeeds))
    values = []
    for value in airspeeds:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise ConfigError("flow.airspeeds_ms", "airspeeds_ms", "positive airspeeds [m/s]", repr(value))
        values.append(float(value))
    if len(set(values)) != len(values):
        raise ConfigError("flow.airspeeds_ms", "airspeeds_ms", "distinct airspeeds", str(values))
    design = flow.get("airspeed_ms")
    if isinstance(design, bool) or not isinstance(design, (int, float)) or float(design) not in values:
        raise ConfigError("flow.airspeed_ms", "airspeed_ms",
                          f"the design airspeed, one of flow.airspeeds_ms = {values}", repr(design))
    rho = flow.get("air_density_kgm3")
    if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not np.isfinite(rho) or rho <= 0:
        raise ConfigError("flow.air_density_kgm3", "air_density_kgm3", "a positive air density [kg/m^3]",
                          repr(rho))
    return values, float(rho)


def lag_poles_from_config(cfg_rfa, k: np.ndarray) -> np.ndarray:
    """``model.rfa.lag_poles`` (explicit) or ``n_lags`` geometric poles over the k table."""
    from pipeline.model.rfa import default_lag_poles

    if cfg_rfa.get("lag_poles") is not None:
        poles = np.asarray(list(cfg_rfa.lag_poles), dtype=float)
        if np.any(poles <= 0):
            raise ConfigError("model.rfa", "lag_poles", "positive reduced lag roots", str(poles.tolist()))
        return poles
    n = int(cfg_rfa.n_lags)
    if n < 0:
        raise ConfigError("model.rfa", "n_lags", "a non-negative integer", str(n))
    return default_lag_poles(k, n)
