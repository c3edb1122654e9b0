"""Schema of ``conf/report`` (the HTML report). Labels and metric keys are templates of
:mod:`pipeline.io.metric_keys`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from pipeline.io.errors import ConfigError
from pipeline.settings.fields import flag, positive, value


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
