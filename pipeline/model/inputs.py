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
import numpy as np

from pipeline.io.errors import ConfigError
from pipeline.settings import FlowConfig, ModelConfig, PathsConfig
from pipeline.settings.model import RfaConfig

SOURCES = ("demonstrator", "file")


def model_source(model: ModelConfig) -> str:
    """``model.source`` of the typed ``model`` group (one of :data:`SOURCES`, checked by the schema)."""
    return str(model.source)


def demonstrator_path(paths: PathsConfig) -> Path:
    """Where the demonstrator stage writes its raw matrices (and nothing else): ``paths.demonstrator_matrices``
    of the typed ``paths`` group (a non-empty path, checked by the schema)."""
    return Path(paths.demonstrator_matrices)


def raw_matrices_path(model: ModelConfig, paths: PathsConfig) -> Path:
    """The raw-matrix file the model stages read (``paths.raw_matrices`` of the typed ``paths`` group), after
    checking it agrees with ``model.source`` (typed ``model`` group)."""
    source = model_source(model)
    own = demonstrator_path(paths)
    path = paths.raw_matrices
    same = _same_file(Path(path), own)
    if source == "demonstrator" and not same:
        raise ConfigError("paths.raw_matrices", "raw_matrices",
                          f"the demonstrator's output {own} while model.source = demonstrator "
                          f"(to use your own file, set model.source=file)", repr(path))
    if source == "file" and same:
        raise ConfigError("paths.raw_matrices", "raw_matrices",
                          f"your own matrices file with model.source = file, not the demonstrator's output {own} "
                          f"(copy it elsewhere, e.g. data/raw/mywing.mat)", repr(path))
    if source == "file" and Path(path).resolve().is_relative_to(own.parent.resolve()):
        # the demonstrator's folder is generated (and DVC-tracked as its output's): a file there is not the
        # user's to keep (README, "Bringing your own data")
        raise ConfigError("paths.raw_matrices", "raw_matrices",
                          f"your own matrices file outside the demonstrator's generated folder {own.parent} "
                          f"(paths.demonstrator_matrices; e.g. data/raw/mywing.mat)", repr(path))
    return Path(path)


def _same_file(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def check_flow(flow: FlowConfig) -> tuple[list[float], float]:
    """``(airspeeds [m/s], density [kg/m^3])`` of the typed ``flow`` group (:class:`~pipeline.settings.FlowConfig`:
    positive, distinct airspeeds containing ``flow.airspeed_ms``, a positive density, checked by the schema); the
    airspeeds are every one with a model (:meth:`~pipeline.settings.FlowConfig.assembled_airspeeds`)."""
    return flow.assembled_airspeeds(), float(flow.air_density_kgm3)


def lag_poles_from_config(rfa: RfaConfig, k: np.ndarray) -> np.ndarray:
    """``model.rfa.lag_poles`` (explicit) or ``n_lags`` geometric poles over the k table ``k`` (reduced
    frequencies, shape (n_k,)) of the typed ``model.rfa`` group (positive poles, ``n_lags`` >= 0, checked by the
    schema)."""
    from pipeline.model.rfa import default_lag_poles

    if rfa.lag_poles is not None:
        return np.asarray(list(rfa.lag_poles), dtype=float)
    return default_lag_poles(k, int(rfa.n_lags))
