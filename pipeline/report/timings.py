"""Stage wall times for the report and ``metrics/timings/pipeline.json``, as the stages recorded them.

DVC does not record how long a stage ran; the stage runner (:class:`pipeline.io.stage.Stage`) does, in
``<paths.metrics>/timings/<stage>.json`` (``train@flap4`` -> ``train_flap4.json``), key ``stage_wall_s`` (from
the stage's start to the moment its outputs are complete, MLflow logging included). This module reads that file
for every stage of ``dvc.yaml`` (``foreach`` stages expanded to ``<stage>@<item>``). Stages without a timings file
are listed as such -- nothing is estimated -- so the sum of the recorded times is a lower bound of a full run.
Timings are not results: they are neither DVC metrics nor inside cached outputs (docs/stage_contracts.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from pipeline.io.stage import timings_file_name

WALL_TIME_KEY = "stage_wall_s"


@dataclass(frozen=True)
class StageTiming:
    stage: str
    wall_s: float | None
    source: str | None   # "<timings file>:stage_wall_s" it was read from; None when not recorded
    note: str


def dvc_stages(dvc_yaml: Path, params: dict | None = None) -> list[str]:
    """The stage names of ``dvc.yaml``, ``foreach`` stages expanded (``train@flap4``), in file order.

    A templated ``foreach`` list (``${model.demonstrator_runs}``) is looked up in ``params`` (default: the
    ``params.yaml`` next to ``dvc_yaml``), as DVC does.
    """
    doc = yaml.safe_load(Path(dvc_yaml).read_text()) or {}
    names = []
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
            names += [f"{name}@{item}" for item in (items if isinstance(items, list) else items.keys())]
        else:
            names.append(name)
    return names


def stage_timings(stages: list[str], timings: dict[str, dict], timings_dir: str = "metrics/timings"
                  ) -> list[StageTiming]:
    """The recorded wall time of every stage (``timings`` maps timings file names to their JSON)."""
    out = []
    for stage in stages:
        # a foreach stage's runner names its file after the stage with its item (train@flap4 -> train_flap4.json)
        # or, when the item only switches the stage on (demonstrator@matrices), after the stage alone
        names = [timings_file_name(stage), timings_file_name(stage.split("@")[0])]
        name = next((n for n in names if n in timings), names[0])
        value = (timings.get(name) or {}).get(WALL_TIME_KEY)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            out.append(StageTiming(stage, float(value), f"{timings_dir}/{name}:{WALL_TIME_KEY}", "whole stage"))
        else:
            out.append(StageTiming(stage, None, None, "no timings file (the stage has not run here)"))
    return out


def pipeline_timings(timings: list[StageTiming], report_wall_s: float) -> dict:
    """The content of ``metrics/timings/pipeline.json``."""
    recorded = [t for t in timings if t.wall_s is not None]
    return {
        "stage_wall_s": {t.stage: (round(t.wall_s, 3) if t.wall_s is not None else None) for t in timings},
        "stage_wall_s_source": {t.stage: {"source": t.source, "covers": t.note} for t in timings},
        "stages_without_wall_time": [t.stage for t in timings if t.wall_s is None],
        "recorded_wall_s_total": round(sum(t.wall_s for t in recorded), 3),
        "report_wall_s": round(report_wall_s, 3),
        "note": "read from the stages' timings files (metrics/timings/<stage>.json); the total is a lower bound "
                "of a full `dvc repro` (stages without a recorded time, and DVC's own overhead, are not included)",
    }
