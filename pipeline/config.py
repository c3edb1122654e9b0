"""Configuration: compose ``conf/`` with Hydra, and load the composed ``params.yaml`` in stages.

``conf/`` is the single source of truth. DVC's Hydra composition (``dvc exp run``) writes the composed and
resolved configuration to ``params.yaml``; ``dvc repro`` reads that file as it is, so it is committed and kept
in sync (``tests/test_config.py`` fails when it is stale). Regenerate it with::

    python -m pipeline.config compose [override ...]

Stages call :func:`load_params` and receive an :class:`omegaconf.DictConfig`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path
from typing import Any, Sequence

from omegaconf import DictConfig, OmegaConf

REPO_ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = REPO_ROOT / "conf"
PARAMS_FILE = REPO_ROOT / "params.yaml"


def compose_config(overrides: Sequence[str] = (), config_dir: Path = CONF_DIR) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra overrides and resolve all interpolations."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(Path(config_dir).resolve()), version_base=None):
        cfg = compose(config_name="config", overrides=list(overrides))
    OmegaConf.resolve(cfg)
    return cfg


def write_params(overrides: Sequence[str] = (), target: Path = PARAMS_FILE) -> Path:
    """Compose ``conf/`` and write it to ``params.yaml`` exactly as DVC's Hydra composition does."""
    from pipeline.io.atomic import write_text

    write_text(target, OmegaConf.to_yaml(compose_config(overrides)))
    return target


def load_params(path: str | Path = PARAMS_FILE) -> DictConfig:
    """Load the composed parameters a stage runs with."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no composed parameters; run `python -m pipeline.config compose`")
    return OmegaConf.load(path)


def config_hash(cfg: Any) -> str:
    """Short, stable hash of a (sub-)config, stored as provenance in every dataset."""
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    text = json.dumps(cfg, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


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
