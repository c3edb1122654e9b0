"""Configuration: compose ``conf/`` with Hydra, and load the composed ``params.yaml`` in stages.

``conf/`` is the single source of truth. DVC's Hydra composition (``dvc exp run``) writes the composed and
resolved configuration to ``params.yaml``; ``dvc repro`` reads that file as it is, so it is committed and kept
in sync (``tests/test_config.py`` fails when it is stale). Regenerate it with::

    python -m pipeline.config compose [override ...]

Both validate against the typed schema of :mod:`pipeline.settings`: an unknown key, a wrong type, a missing or
out-of-range value is a :class:`~pipeline.io.errors.ConfigError` naming the key, at composition and again when a
stage loads ``params.yaml``. Stages call :func:`load_params` (a typed :class:`omegaconf.DictConfig`) or
:func:`load_settings` (the typed dataclasses of :mod:`pipeline.settings`).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import hashlib
import json
from collections import OrderedDict
from pathlib import Path
from typing import Any, Sequence

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from pipeline import settings
from pipeline.io.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = REPO_ROOT / "conf"
PARAMS_FILE = REPO_ROOT / "params.yaml"


# Composition is a pure function of the overrides and the files of the config folder (the schema is code, and
# conf/ reads no environment), and it costs ~1 s (Hydra's merges, then the schema's): tests and sweeps compose
# the same configurations again and again, so the validated results are kept per process, keyed by the
# folder's content, and handed out as copies that callers may change.
_COMPOSED: "OrderedDict[tuple, DictConfig]" = OrderedDict()
_COMPOSED_MAX = 64


def _config_dir_digest(config_dir: Path) -> str:
    """SHA-256 of every file's relative path and bytes under ``config_dir`` (~1 ms for conf/)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in config_dir.rglob("*") if p.is_file()):
        digest.update(path.relative_to(config_dir).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def compose_config(overrides: Sequence[str] = (), config_dir: Path = CONF_DIR) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra overrides, resolve all interpolations and validate the result.

    Raises :class:`ConfigError` naming the key for an unknown key (``+train.sac.learning_rat=1``), a wrong type
    (``model.dt_s=fast``), a missing value or a value out of range (``flow.airspeed_ms=0``). The same overrides
    on the same folder content give an equal, independent copy of an earlier result (see ``_COMPOSED``)."""
    config_dir = Path(config_dir).resolve()
    key = (tuple(overrides), str(config_dir), _config_dir_digest(config_dir))
    if key in _COMPOSED:
        _COMPOSED.move_to_end(key)
        return copy.deepcopy(_COMPOSED[key])
    cfg = _compose_and_validate(overrides, config_dir)
    _COMPOSED[key] = copy.deepcopy(cfg)
    if len(_COMPOSED) > _COMPOSED_MAX:
        _COMPOSED.popitem(last=False)
    return cfg


def _compose_and_validate(overrides: Sequence[str], config_dir: Path) -> DictConfig:
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException

    settings.register()
    try:
        with initialize_config_dir(config_dir=str(config_dir), version_base=None):
            cfg = compose(config_name="config", overrides=list(overrides))
        OmegaConf.resolve(cfg)
    except (HydraException, OmegaConfBaseException) as exc:
        raise settings.config_error(exc, f"{config_dir} with overrides {list(overrides)}") from None
    settings.validate(cfg, "conf/")
    return cfg


def write_params(overrides: Sequence[str] = (), target: Path = PARAMS_FILE) -> Path:
    """Compose ``conf/`` and write it to ``params.yaml`` exactly as DVC's Hydra composition does."""
    from pipeline.io.atomic import write_text

    write_text(target, OmegaConf.to_yaml(compose_config(overrides)))
    return target


def _load_typed(path: str | Path) -> tuple[DictConfig, settings.RootConfig]:
    """The composed parameters at ``path`` as a typed node and as the validated dataclasses (one validation)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no composed parameters; run `python -m pipeline.config compose`")
    try:
        loaded = OmegaConf.load(path)
    except Exception as exc:  # YAML syntax
        raise ConfigError(str(path), "(file)", "a YAML mapping", str(exc).splitlines()[0]) from None
    cfg = settings.structured(loaded, str(path))
    return cfg, settings.checked(cfg, str(path))


def load_params(path: str | Path = PARAMS_FILE) -> DictConfig:
    """Load the composed parameters a stage runs with, validated against the schema (typed, read-only keys:
    an unknown key raises instead of reading as None)."""
    return _load_typed(path)[0]


def config_for_actuator_set(cfg: DictConfig, actuator_set: str) -> DictConfig:
    """``cfg`` with the training recipe of ``actuator_set``: ``train.by_set[actuator_set]`` (keys of the ``train``
    group that differ for that set) merged onto ``train``, typed and checked again (a bad key or value names
    ``train.by_set.<set>``). ``cfg`` itself when the set has no entry. ``train.by_set`` stays in the result, so
    provenance hashes of the set's outputs see it."""
    recipe = cfg.train.by_set.get(actuator_set) if "by_set" in cfg.train else None
    if not recipe:
        return cfg
    source = f"train.by_set.{actuator_set}"
    if "by_set" in recipe or "actuator_sets" in recipe:
        raise ConfigError(source, "by_set", "keys of the train group other than by_set and actuator_sets",
                          str(sorted(recipe)))
    data = OmegaConf.to_container(cfg, resolve=True)
    try:
        merged = settings.structured(
            OmegaConf.merge(data, {"train": OmegaConf.to_container(recipe, resolve=True)}), source)
        settings.checked(merged, source)
    except ConfigError as exc:    # name the key where it was written: train.by_set.<set>.<key>
        key = exc.source.removeprefix("train.")
        raise ConfigError(f"{source}.{key}" if exc.source.startswith("train.") else exc.source, exc.field,
                          exc.expected, exc.found) from None
    return merged


def load_settings(path: str | Path = PARAMS_FILE) -> settings.RootConfig:
    """The composed parameters as the typed, validated dataclasses of :mod:`pipeline.settings`."""
    return _load_typed(path)[1]


def config_hash(cfg: Any) -> str:
    """Short, stable hash of a (sub-)config, stored as provenance in every dataset."""
    cfg = _plain(cfg)
    text = json.dumps(cfg, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_config_hash(cfg: Any) -> str:
    """:func:`config_hash` of the composed configuration ``cfg`` less ``paths`` and ``mlflow`` (where outputs and
    runs go does not change what is computed: a sweep job and the DVC stage with the same settings share it)."""
    data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    return config_hash({k: v for k, v in data.items() if k not in ("paths", "mlflow")})


def run_context(cfg: Any) -> settings.RunContext:
    """The :class:`~pipeline.settings.root.RunContext` of a composed config (its typed ``mlflow`` group,
    ``train.mlflow_artifacts``, :func:`run_config_hash` and ``seed``), for the stage modules' MLflow runs."""
    from pipeline.settings.root import MlflowConfig, RunContext

    return RunContext(mlflow=settings.group(cfg.mlflow, MlflowConfig, "mlflow"),
                      artifacts_dir=str(cfg.train.mlflow_artifacts), config_hash=run_config_hash(cfg),
                      seed=int(cfg.seed) if "seed" in cfg else None)


def training_settings(cfg: Any) -> settings.TrainingSettings:
    """The :class:`~pipeline.settings.root.TrainingSettings` of a composed config: its typed ``train``, ``gust``,
    ``flow``, ``verify`` and ``actuators`` groups, ``seed`` and the default gate plant's identified file
    (``<paths.actuators>/<verify.identified_file>``, relative to the working directory as written)."""
    from pipeline.settings.root import TrainingSettings

    verify = settings.group(cfg.verify, settings.VerifyConfig, "verify")
    paths = settings.group(cfg.paths, settings.PathsConfig, "paths")
    return TrainingSettings(train=settings.group(cfg.train, settings.TrainConfig, "train"),
                            gust=settings.group(cfg.gust, settings.GustConfig, "gust"),
                            flow=settings.group(cfg.flow, settings.FlowConfig, "flow"), verify=verify,
                            actuators=settings.group(cfg.actuators, settings.ActuatorsConfig, "actuators"),
                            seed=int(cfg.seed),
                            gate_identified_path=str(Path(paths.actuators) / str(verify.identified_file)))


def scenario_settings(cfg: Any) -> dict[str, Any]:
    """The typed ``flow``, ``gust`` and ``verify`` groups of a composed config as keyword arguments
    (``flow=``, ``gust=``, ``verify=``) of :class:`pipeline.verification.scenarios.Scenario` and
    :class:`pipeline.control.gates.GateEvaluator`."""
    return {"flow": settings.group(cfg.flow, settings.FlowConfig, "flow"),
            "gust": settings.group(cfg.gust, settings.GustConfig, "gust"),
            "verify": settings.group(cfg.verify, settings.VerifyConfig, "verify")}


def profile_of(params: Any, config_dir: Path = CONF_DIR) -> tuple[str, list[str]]:
    """Which composition of ``conf/`` the resolved ``params`` are: ``("default", [])`` for the plain composition,
    ``("ci", [])`` for ``+profile=ci`` (each file of ``conf/profile/``), else the nearest of them and the dotted
    keys where ``params`` differ from it (an experiment's ``-S`` overrides, hand edits)."""
    from pipeline.io.provenance import differences

    plain = _plain(params)
    candidates = ["default", *sorted(p.stem for p in (Path(config_dir) / "profile").glob("*.yaml"))]
    best = None
    for name in candidates:
        overrides = [] if name == "default" else [f"+profile={name}"]
        composed = OmegaConf.to_container(compose_config(overrides, config_dir), resolve=True)
        keys = [key for key, _, _ in differences(composed, plain)]
        if best is None or len(keys) < len(best[1]):
            best = (name, keys)
    return best


def _plain(cfg: Any) -> Any:
    """A (sub-)config -- DictConfig, typed settings dataclass, or mappings of them -- as plain containers."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        return dataclasses.asdict(cfg)
    if isinstance(cfg, dict):
        return {k: _plain(v) for k, v in cfg.items()}
    return cfg


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    compose_cmd = sub.add_parser("compose", help="compose conf/ into params.yaml")
    compose_cmd.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. train=flaps34")
    compose_cmd.add_argument("--output", type=Path, default=PARAMS_FILE)
    args = parser.parse_args(argv)
    if args.command == "compose":
        from pipeline.io.stage import stage_main

        print(stage_main("compose", lambda: write_params(args.overrides, args.output)))


if __name__ == "__main__":
    main()
