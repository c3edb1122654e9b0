"""What the report is made of: the figures and metrics files of each section, found on disk.

A section names a folder under ``plots/`` (searched recursively for PNG files) and metrics files under
``metrics/`` (glob patterns). A section with nothing on disk is *missing*: the report lists it as such, and
only a section marked ``required`` stops the stage.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.io.errors import InputError
from pipeline.io.metric_keys import KeyContext
from pipeline.settings import FlowConfig
from pipeline.settings.report import ReportConfig


@dataclass(frozen=True)
class SectionSpec:
    """One report section as configured in ``report.sections``."""

    key: str
    title: str
    paper: str               # which figures/sections of the paper it corresponds to
    plots: str               # folder under the plots root, searched recursively for *.png
    metrics: tuple[str, ...]  # glob patterns under the metrics root
    required: bool


@dataclass(frozen=True)
class Figure:
    """A PNG file and its bytes as base64 text (for a ``data:`` URI)."""

    path: Path       # relative to the plots root, e.g. ``train/flap4/training_statistics.png``
    base64: str


@dataclass
class Section:
    spec: SectionSpec
    figures: list[Figure] = field(default_factory=list)
    metrics: dict[str, dict] = field(default_factory=dict)   # file name -> parsed JSON

    @property
    def missing(self) -> bool:
        return not self.figures and not self.metrics


def section_specs(report_cfg: ReportConfig) -> list[SectionSpec]:
    """Validated section specifications from ``cfg.report.sections`` (typed by :mod:`pipeline.settings`)."""
    specs = []
    for i, s in enumerate(report_cfg.sections):
        for key in ("key", "title", "plots"):
            if not str(getattr(s, key)):
                raise InputError(f"report.sections[{i}]", key, "a non-empty string", repr(getattr(s, key)))
        specs.append(SectionSpec(key=str(s.key), title=str(s.title), paper=str(s.paper), plots=str(s.plots),
                                 metrics=tuple(str(m) for m in s.metrics), required=bool(s.required)))
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        raise InputError("report.sections", "key", "unique section keys", str(keys))
    return specs


def encode_png(path: Path) -> str:
    """Base64 text of a PNG file; refuses files that are not PNG (a broken figure would embed silently)."""
    data = Path(path).read_bytes()
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        raise InputError(str(path), "(file signature)", "a PNG image", repr(data[:8]))
    return base64.b64encode(data).decode("ascii")


def parse_metrics(text: str, source: str) -> dict:
    """One metrics file's JSON object; ``source`` names it in the error (a path, ``HEAD:metrics/model.json``)."""
    try:
        payload = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(source, "(JSON)", "valid JSON", str(err)) from None
    if not isinstance(payload, dict):
        raise InputError(source, "(top level)", "a JSON object", type(payload).__name__)
    return payload


def load_metrics_file(path: Path, summaries_root: Path | None = None) -> dict:
    """The metrics file ``path``, or its full summary ``<summaries_root>/<name>`` where that exists (the metrics
    file holds the headline of it, :mod:`pipeline.io.headline`)."""
    if summaries_root is not None and (Path(summaries_root) / Path(path).name).is_file():
        path = Path(summaries_root) / Path(path).name
    return parse_metrics(Path(path).read_text(), str(path))


def collect_section(spec: SectionSpec, plots_root: Path, metrics_root: Path,
                    summaries_root: Path | None = None) -> Section:
    """Figures (sorted by path) and metrics files (their full summaries where there are) of one section; raises
    if a required section is missing."""
    section = Section(spec)
    folder = Path(plots_root) / spec.plots
    if folder.is_dir():
        for png in sorted(folder.rglob("*.png")):
            section.figures.append(Figure(png.relative_to(plots_root), encode_png(png)))
    for pattern in spec.metrics:
        for path in sorted(Path(metrics_root).glob(pattern)):
            section.metrics[path.name] = load_metrics_file(path, summaries_root)
    if spec.required and section.missing:
        raise InputError(str(folder), spec.key, f"figures under {folder} or metrics {list(spec.metrics)} "
                         "(required section; set report.sections[].required=false to allow it missing)", "none")
    return section


def all_metrics(metrics_root: Path, summaries_root: Path | None = None) -> dict[str, dict]:
    """Every ``*.json`` under the metrics root, by file name (its full summary from ``summaries_root`` where
    there is one), and every timings file under its ``timings/`` folder as ``timings/<name>`` (the headline
    table may cite any of them)."""
    root = Path(metrics_root)
    found = {p.name: load_metrics_file(p, summaries_root) for p in sorted(root.glob("*.json"))}
    found.update({f"timings/{p.name}": load_metrics_file(p) for p in sorted(root.glob("timings/*.json"))})
    return found


# Metrics files that record the reference frequency, in the order they are asked: the assemble stage's first
# (the frequency it found on the wing), then the stages that repeat it (a checkout with only some of them).
REFERENCE_FREQUENCY_FILES = ("model.json", "verify.json", "controllers.json", "baselines.json", "compare.json")


def key_context(flow: FlowConfig, metrics: dict[str, dict], metrics_root: str = "metrics") -> KeyContext:
    """What the key templates of the report and the docs tables refer to: the run's reference frequency
    ``reference_frequency_hz`` (from the first file of :data:`REFERENCE_FREQUENCY_FILES` that records it) and
    the airspeeds of the typed ``flow`` group."""
    for file in REFERENCE_FREQUENCY_FILES:
        value = metrics.get(file, {}).get("reference_frequency_hz")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return KeyContext(reference_hz=float(value), airspeeds_ms=tuple(float(u) for u in flow.airspeeds_ms),
                              design_airspeed_ms=float(flow.airspeed_ms))
    raise InputError(f"{metrics_root}/model.json", "reference_frequency_hz",
                     "the reference frequency [Hz] written by the assemble stage", "none")
