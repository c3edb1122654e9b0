"""The typed configuration schema: one dataclass per config group, validated once, where the config enters.

``conf/`` is composed by Hydra onto :class:`RootConfig` (registered in Hydra's ConfigStore as
``gla_pipeline_schema``, first in the defaults list of ``conf/config.yaml``), so an unknown key, a value of the
wrong type or a missing value fails at composition -- ``python -m pipeline.config compose``, ``dvc exp run``
(DVC finds the registration through ``hydra.plugins_path`` in ``.dvc/config``) and ``python -m pipeline.sweep``
-- with the key named. :func:`validate` then checks the ranges and the relations between keys (declared in the
group modules) and returns the typed objects; :func:`pipeline.config.load_params` runs the same checks on the
composed ``params.yaml`` every stage reads, so a hand-edited file fails the same way.

Library code takes the typed group objects (e.g. :class:`TrainConfig`) instead of the root config: the stage
modules convert the composed config once (``tests/test_typed_boundary.py`` checks that no function below them
takes it). To add a key: add the field (with its range) to the group's dataclass here and the value to the
group's yaml.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import (ConfigKeyError, MissingMandatoryValue, OmegaConfBaseException, ValidationError)

from pipeline.io.errors import ConfigError
from pipeline.settings.actuators import ActuatorsConfig, IdentifyConfig, RigConfig
from pipeline.settings.comparison import BaselinesConfig, ControllersConfig
from pipeline.settings.fields import check_fields
from pipeline.settings.flow import FlowConfig, GustConfig
from pipeline.settings.model import ModelConfig
from pipeline.settings.report import ReportConfig
from pipeline.settings.root import MlflowConfig, PathsConfig, RootConfig, TrainingSettings
from pipeline.settings.train import TrainConfig
from pipeline.settings.verify import VerifyConfig
from pipeline.settings.windtunnel import CompareConfig, WindtunnelConfig
from pipeline.settings.wing import WingConfig

SCHEMA_NAME = "gla_pipeline_schema"

REMOVED_KEYS = {
    "train.airspeed_ms": "flow.airspeed_ms",
    "baselines.design_airspeed_ms": "flow.airspeed_ms",
    "windtunnel.airspeed_ms": "flow.airspeed_ms",
    "compare.reference_frequency_hz": "gust.reference_frequency_hz",
    "baselines.reference_frequency_hz": "gust.reference_frequency_hz",
}
"""Keys removed by issue 12 and the one key that replaced them (named in the error)."""

__all__ = ["RootConfig", "WingConfig", "FlowConfig", "GustConfig", "ModelConfig", "ActuatorsConfig", "RigConfig",
           "IdentifyConfig", "TrainConfig", "VerifyConfig", "WindtunnelConfig", "CompareConfig", "BaselinesConfig",
           "ControllersConfig", "ReportConfig", "PathsConfig", "MlflowConfig", "TrainingSettings", "SCHEMA_NAME",
           "register",
           "structured", "typed", "group", "validate", "checked", "config_error"]


def register() -> None:
    """Store :class:`RootConfig` in Hydra's ConfigStore as ``gla_pipeline_schema`` (idempotent)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name=SCHEMA_NAME, node=RootConfig)


def config_error(exc: Exception, source: str = "config") -> ConfigError:
    """An OmegaConf/Hydra error about a key as a :class:`ConfigError` naming the full key."""
    cause = exc
    while not isinstance(cause, OmegaConfBaseException) and cause.__cause__ is not None:
        cause = cause.__cause__
    key = getattr(cause, "full_key", None) or ""
    full_text = str(getattr(cause, "msg", None) or cause)
    text = full_text.splitlines()[0]
    if not key:   # Hydra's composition errors carry OmegaConf's message as text: "... full_key: train.x ..."
        found = re.search(r"full_key: (\S+)", full_text)
        if found:
            key = found.group(1)
            unknown = re.search(r"Key '[^']+' not in '[^']+'", full_text)
            text = unknown.group(0) if unknown else text
    if not key:
        return ConfigError(source, "(config)", "a valid configuration", text)
    leaf = str(key).rsplit(".", 1)[-1]
    if isinstance(cause, ConfigKeyError) or "not in" in text:
        replacement = REMOVED_KEYS.get(str(key))
        if replacement:
            expected = f"no '{key}': it was removed, use {replacement}"
        else:
            close = _close_keys(str(key))
            hint = f"; did you mean {' or '.join(close)}" if close else ""
            expected = f"a key of the schema (pipeline/settings){hint}"
        return ConfigError(str(key), leaf, expected, "an unknown key")
    if isinstance(cause, MissingMandatoryValue):
        return ConfigError(str(key), leaf, "a value", "none (missing)")
    if isinstance(cause, ValidationError):
        return ConfigError(str(key), leaf, "a value of the declared type", text)
    return ConfigError(str(key), leaf, "a valid value", text)


def _close_keys(key: str) -> list[str]:
    """Keys of the schema next to ``key`` that are spelled like it."""
    import difflib

    parent, _, leaf = key.rpartition(".")
    try:
        node = OmegaConf.structured(RootConfig)
        node = OmegaConf.select(node, parent, throw_on_missing=False) if parent else node
        names = [str(k) for k in node.keys()] if isinstance(node, DictConfig) else []
    except OmegaConfBaseException:
        return []
    return [f"{parent}.{n}" if parent else n for n in difflib.get_close_matches(leaf, names, n=2)]


def typed(node: Any) -> Any:
    """A schema node as its dataclass (a typed DictConfig of :func:`structured` or :func:`pipeline.config.load_params`,
    or already a dataclass); library functions that take typed settings call it on what they are given."""
    if isinstance(node, DictConfig) and OmegaConf.get_type(node) not in (None, dict):
        return OmegaConf.to_object(node)
    return node


def group(node: Any, schema: type, key: str) -> Any:
    """The config group ``node`` at ``key`` (e.g. ``"train"``, ``"gust.chirp"``) as its validated ``schema``
    dataclass, for library functions that take typed settings.

    The dataclass itself or a typed node (:func:`pipeline.config.load_params`, ``compose_config``) is taken as it
    is, a plain mapping is merged onto the schema (unknown keys, wrong types fail); either way the group's ranges
    and relations are checked again (about a millisecond: a config changed in place after loading fails too), so
    the errors are the schema's and name the full key. Relations across groups are checked at load only."""
    if isinstance(node, schema):
        obj = node
    elif isinstance(node, DictConfig) and OmegaConf.get_type(node) is schema:
        obj = OmegaConf.to_object(node)
    else:
        plain = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
        base: Any = OmegaConf.structured(schema)
        for part in reversed(key.split(".")):
            base, plain = OmegaConf.create({part: base}), {part: plain}
        try:
            obj = OmegaConf.to_object(OmegaConf.select(OmegaConf.merge(base, plain), key))
        except OmegaConfBaseException as exc:
            raise config_error(exc, key) from None
    check_fields(obj, key)
    return obj


def structured(cfg: Any, source: str = "config") -> DictConfig:
    """``cfg`` (a mapping or a DictConfig) merged onto the schema: unknown keys, wrong types -> ConfigError."""
    try:
        return OmegaConf.merge(OmegaConf.structured(RootConfig), cfg)
    except OmegaConfBaseException as exc:
        raise config_error(exc, source) from None


def _appended_keys(node: Any) -> bool:
    """Whether a typed node holds a key its dataclass does not declare, anywhere below it (Hydra's
    ``+key=value`` appends one even to a structured node)."""
    if isinstance(node, DictConfig):
        schema = OmegaConf.get_type(node)
        if dataclasses.is_dataclass(schema) and not set(node.keys()) <= {f.name for f in dataclasses.fields(schema)}:
            return True
        return any(_appended_keys(value) for value in node.values())
    if isinstance(node, ListConfig):
        return any(_appended_keys(item) for item in node)
    return False   # a leaf


def validate(cfg: Any, source: str = "config") -> RootConfig:
    """Check types, ranges and cross-key relations of a composed config; the typed :class:`RootConfig`.

    Raises :class:`ConfigError` naming the key (``source``: where the config came from, for errors without a
    key). A node Hydra composed onto the schema (types checked by its merges) with no appended key is checked
    as it is; anything else -- a mapping, or a node with a ``+key`` the schema does not know -- is merged onto a
    fresh schema first, whose error names the key (the merge is ~0.4 s, most of a validation)."""
    if isinstance(cfg, DictConfig) and OmegaConf.get_type(cfg) is RootConfig:
        try:
            appended = _appended_keys(cfg)
        except OmegaConfBaseException:   # e.g. a missing value: the fresh merge below names it
            appended = True
        if not appended:
            return checked(cfg, source)
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    return checked(structured(cfg, source), source)


def checked(typed: DictConfig, source: str = "config") -> RootConfig:
    """The ranges and relations of ``typed`` (a result of :func:`structured`) checked; the typed objects."""
    try:
        settings = OmegaConf.to_object(typed)
    except OmegaConfBaseException as exc:
        raise config_error(exc, source) from None
    check_fields(settings, "")
    return settings
