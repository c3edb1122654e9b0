"""Schema of ``conf/report`` (the HTML report). Labels and metric keys are templates of
:mod:`pipeline.io.metric_keys`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from pipeline.io.errors import ConfigError
from pipeline.settings.fields import flag, positive, value


@dataclass
class FindingsConfig:
    """The rules of the findings table (pipeline/report/findings.py): each threshold beside the paper's number it
    is measured against. A finding agrees within the tolerance, else it differs, better or worse than the paper."""

    p1_min_reduction_db: float = positive("[dB] every 1-cos gust reduced by at least this")
    p2_paper_reduction_pct: List[float] = value(doc="[%] the paper's 8.6 Hz reductions, one and two generators")
    p2_drop_tolerance_points: float = positive("[%-points] a drop within this of the paper's agrees")
    p2_min_reduction_pct: float = positive("[%] one generator, the deployment target")
    p3_rate_reach_fraction: float = value(gt=0, le=1, doc="the flap rate reaches this fraction of the cut limit")
    p3_scatter_factor: float = positive("the WRBM rise must exceed this many per-cycle standard deviations")
    p4_max_overshoot_pct: float = positive("[%]")
    p5_paper_attenuation_db: List[float] = value(increasing=True, doc="[dB] the paper's range at 30 m/s")
    p5_attenuation_tolerance_db: float = value(ge=0, doc="[dB]")
    p5_paper_spillover_db: float = value(doc="[dB] the paper's amplification at the highest airspeed")
    p5_spillover_tolerance_db: float = value(ge=0, doc="[dB]")
    gain_margin_min_db: float = positive("[dB] MIL-F-9490D")
    phase_margin_min_deg: float = positive("[deg] MIL-F-9490D")
    limit_cycle_flap_std_max_deg: float = positive("[deg]")
    limit_cycle_hf_flap_rms_max_deg: float = positive("[deg]")


@dataclass
class SectionConfig:
    key: str = value()
    title: str = value()
    paper: str = ""
    plots: str = value()
    metrics: List[str] = value()
    required: Any = flag(False)


@dataclass
class ColumnConfig:
    label: str = value()
    unit: str = ""
    keys: List[str] = field(default_factory=list)
    referenced_by: Optional[str] = value(default=None, doc="entry key holding '<file>:<dotted.key>' of the value shown")

    def check(self, path: str) -> None:
        if not self.keys and not self.referenced_by:
            raise ConfigError(path, "keys", "a non-empty keys list or referenced_by", "neither")


@dataclass
class ControllerTableConfig:
    section: str = value()
    metrics_file: str = value()
    columns: List[ColumnConfig] = value(nonempty=True)


@dataclass
class SourceConfig:
    label: str = value()
    metric: str = value(doc='"<metrics file>:<dotted key>" (a template)')

    def check(self, path: str) -> None:
        if ":" not in self.metric:
            raise ConfigError(f"{path}.metric", "metric", "'<file>:<dotted.key>'", repr(self.metric))


@dataclass
class HeadlineRowConfig:
    quantity: str = value()
    paper: str = value()
    paper_range: Optional[List[float]] = value(increasing=True, default=None)
    unit: str = ""
    scale: float = positive(default=1.0)
    sources: List[SourceConfig] = value(nonempty=True)


@dataclass
class ReportConfig:
    title: str = value()
    output: str = value()
    plot_data_dir: str = value()
    sections: List[SectionConfig] = value(nonempty=True)
    controller_table: Optional[ControllerTableConfig] = None
    headline: List[HeadlineRowConfig] = value()
    findings: FindingsConfig = field(default_factory=FindingsConfig)
