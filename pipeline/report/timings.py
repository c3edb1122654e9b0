"""Stage wall times for ``metrics/pipeline.json``, as the stages themselves recorded them.

DVC does not record how long a stage ran, so this module reads what each stage wrote: for every stage of
``dvc.yaml`` (``foreach`` stages expanded to ``<stage>@<item>``) it looks into the metrics files the stage
declares for the first of ``report.wall_time_keys`` that holds a number. Stages that record no wall time are
listed as such — nothing is estimated — so the sum of the recorded times is a lower bound of a full run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from pipeline.report.headline import lookup


@dataclass(frozen=True)
class WallTimeKey:
    key: str    # dotted key inside a metrics file
    note: str   # what the number covers (whole stage, training loop only, ...)


@dataclass(frozen=True)
class StageTiming:
    stage: str
    wall_s: float | None
    source: str | None   # "<metrics file>:<key>" it was read from; None when not recorded
    note: str


def dvc_stage_metrics(dvc_yaml: Path, params: dict | None = None) -> dict[str, list[str]]:
    """Stage name -> metrics file paths it declares, with ``foreach`` stages expanded (``train@flap4``).

    A templated ``foreach`` list (``${model.demonstrator_runs}``) is looked up in ``params`` (default: the
    ``params.yaml`` next to ``dvc_yaml``), as DVC does.
    """
    doc = yaml.safe_load(Path(dvc_yaml).read_text()) or {}
    stages = {}
    for name, stage in (doc.get("stages") or {}).items():
        if "foreach" in stage:
            items = stage["foreach"]
            if isinstance(items, str) and items.startswith("${") and items.endswith("}"):
                if params is None:
                    params_file = Path(dvc_yaml).with_name("params.yaml")
                    params = (yaml.safe_load(params_file.read_text()) or {}) if params_file.exists() else {}
                node = params
                for part in items[2:-1].split("."):
                    node = node.get(part) if isinstance(node, dict) else None
                items = [] if node is None else node
            items = list(items) if isinstance(items, list) else list(items.keys())
            for item in items:
                stages[f"{name}@{item}"] = [m.replace("${item}", str(item)) for m in _metric_paths(stage["do"])]
        else:
            stages[name] = _metric_paths(stage)
    return stages


def _metric_paths(stage: dict) -> list[str]:
    paths = []
    for entry in stage.get("metrics") or []:
        paths.extend(entry.keys() if isinstance(entry, dict) else [entry])
    return [str(p) for p in paths]


def stage_timings(stage_metrics: dict[str, list[str]], metrics: dict[str, dict],
                  keys: list[WallTimeKey]) -> list[StageTiming]:
    """The recorded wall time of every stage (``metrics`` maps metrics file names to their JSON)."""
    timings = []
    for stage, paths in stage_metrics.items():
        found = None
        for path in paths:
            for key in keys:
                reference = f"{Path(path).name}:{key.key}"
                value = lookup(metrics, reference)
                if value is not None:
                    found = StageTiming(stage, value, f"{path}:{key.key}", key.note)
                    break
            if found:
                break
        timings.append(found or StageTiming(stage, None, None, "the stage records no wall time"))
    return timings


def pipeline_metrics(timings: list[StageTiming], report_wall_s: float) -> dict:
    """The content of ``metrics/pipeline.json``."""
    recorded = [t for t in timings if t.wall_s is not None]
    return {
        "stage_wall_s": {t.stage: (round(t.wall_s, 3) if t.wall_s is not None else None) for t in timings},
        "stage_wall_s_source": {t.stage: {"source": t.source, "covers": t.note} for t in timings},
        "stages_without_wall_time": [t.stage for t in timings if t.wall_s is None],
        "recorded_wall_s_total": round(sum(t.wall_s for t in recorded), 3),
        "report_wall_s": round(report_wall_s, 3),
        "note": "read from the stages' own metrics files; the total is a lower bound of a full `dvc repro` "
                "(stages without a recorded time, and DVC's own overhead, are not included)",
    }
