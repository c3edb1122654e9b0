"""Stage ``report``: one self-contained HTML report of the pipeline run, plus plot data and stage times.

Usage::

    python -m pipeline.report.report

Reads ``params.yaml`` (``cfg.report``), the figures under ``<paths.plots>/`` and the metrics under
``<paths.metrics>/`` of every stage, the training histories ``<paths.policies>/<set>/training_history.json`` and
the verification spectra ``<paths.verify>/{airspeed_spectra,actuator_sets}.nc``. Writes:

- ``<report.output>`` (default ``data/report/report.html``): figures embedded as base64 PNG, the headline table
  next to the paper's values, the composed configuration and the package versions;
- ``<report.plot_data_dir>/*.csv``: training curves and attenuation spectra for ``dvc plots``;
- ``<paths.metrics>/pipeline.json``: which of the paper's findings this run reproduces (a DVC metric);
- ``<paths.metrics>/timings/pipeline.json``: the stage wall times the stages recorded
  (``<paths.metrics>/timings/<stage>.json``, see :mod:`pipeline.report.timings`).

The report reads the timings files too (stage times, training time, design effort): it is the one output that
holds run-to-run values (and its creation time), so its bytes differ between two runs of the same config;
nothing downstream reads it. Absent inputs of optional sections are listed as missing in the report; a required
section without any figure or metrics file stops the stage before anything is written. The outputs appear
together (:class:`~pipeline.io.stage.Stage`).
"""

from __future__ import annotations

import sys
from datetime import datetime, timezone
from pathlib import Path

import yaml

from pipeline.config import PARAMS_FILE, REPO_ROOT, config_hash, load_settings, profile_of
from pipeline.io.atomic import write_json, write_text
from pipeline.io.headline import summaries_dir, summary_file, write_metrics
from pipeline.settings import FlowConfig, RootConfig, group
from pipeline.settings.report import FindingsConfig
from pipeline.io.stage import Stage, stage_main
from pipeline.report import plot_data
from pipeline.report.controller_table import controller_table
from pipeline.report.findings import check_findings, findings_summary, flatten, sac_against_baseline
from pipeline.report.headline import headline_rows
from pipeline.report.html import ReportContent, render
from pipeline.report.inputs import all_metrics, collect_section, key_context, section_specs
from pipeline.report.provenance import run_environment
from pipeline.report.timings import StageTiming, dvc_stages, pipeline_timings, stage_timings


def plot_tables(cfg, root: Path) -> dict[str, str]:
    """CSV file name -> text, for every stage output that exists (the others are simply not exported)."""
    tables = {}
    for name in cfg.train.actuator_sets:
        history = root / cfg.paths.policies / str(name) / "training_history.json"
        if history.exists():
            tables[f"training_{name}.csv"] = plot_data.training_curve_csv(history)
    spectra = {"attenuation_airspeeds.csv": ("airspeed_spectra.nc", "airspeed", "{:g}ms"),
               "attenuation_actuator_sets.csv": ("actuator_sets.nc", "actuator_set", "{}")}
    for csv_name, (nc_name, dim, fmt) in spectra.items():
        path = root / cfg.paths.verify / nc_name
        if path.exists():
            tables[csv_name] = plot_data.attenuation_csv(path, dim, fmt)
    return tables


def build_report(cfg: RootConfig, root: Path = REPO_ROOT, params_file: Path = PARAMS_FILE,
                 dvc_yaml: Path | None = None) -> dict:
    """Collect, render and write everything; returns the contents of ``metrics/timings/pipeline.json`` and
    ``metrics/pipeline.json`` in one dict.

    All inputs are read and checked before the first file is written; the outputs appear together.
    """
    rc = cfg.report
    metrics_root = root / cfg.paths.metrics
    timings_dir = metrics_root / "timings"
    outputs = sorted({(root / rc.output).parent, root / rc.plot_data_dir})
    outputs = [p for p in outputs if not any(p != q and p.is_relative_to(q) for q in outputs)]
    with Stage("report", dirs=outputs, files=[metrics_root / "pipeline.json", summary_file(metrics_root / "pipeline.json"),
                                             timings_dir / "pipeline.json"],
               timings_dir=timings_dir) as stage:
        return _build(cfg, root, params_file, dvc_yaml, stage)


def _build(cfg, root: Path, params_file: Path, dvc_yaml: Path | None, stage: Stage) -> dict:
    rc = cfg.report
    plots_root, metrics_root = root / cfg.paths.plots, root / cfg.paths.metrics
    summaries_root = summaries_dir(metrics_root)
    sections = [collect_section(spec, plots_root, metrics_root, summaries_root) for spec in section_specs(rc)]
    metrics = all_metrics(metrics_root, summaries_root)
    context = key_context(group(cfg.flow, FlowConfig, "flow"), metrics, str(cfg.paths.metrics))
    headline = headline_rows(rc.headline, metrics, context)
    table = (controller_table(rc.controller_table, metrics, context, f"{cfg.paths.metrics}/")
             if rc.controller_table is not None else None)
    dvc_yaml = root / "dvc.yaml" if dvc_yaml is None else dvc_yaml
    timings = stage_timings(dvc_stages(dvc_yaml) if dvc_yaml.exists() else [],
                            {name.split("/", 1)[1]: payload for name, payload in metrics.items()
                             if name.startswith("timings/")}, f"{cfg.paths.metrics}/timings")
    tables = plot_tables(cfg, root)
    where = dict(reference_hz=context.reference_hz, airspeeds_ms=context.airspeeds_ms,
                 nominal_airspeed_ms=context.design_airspeed_ms)
    where["envelope_airspeeds_ms"] = [float(u) for u in cfg.flow.envelope_airspeeds_ms]
    where["rules"] = group(rc.findings, FindingsConfig, "report.findings")
    findings = check_findings(flatten(metrics.get("verify.json", {})), flatten(metrics.get("compare.json", {})),
                              sets=[str(s) for s in cfg.verify.actuator_sets], **where)
    controllers = metrics.get("controllers.json", {}).get("controllers")
    comparison = (sac_against_baseline(controllers, str(cfg.verify.nominal_set), **where)
                  if controllers else None)
    params = yaml.safe_load(Path(params_file).read_text())
    profile, changes = profile_of(params)
    content = ReportContent(title=str(rc.title), created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                            sections=sections, headline=headline, timings=timings,
                            params_yaml=Path(params_file).read_text(), environment=run_environment(root),
                            controller_table=table, findings=findings,
                            baseline_comparison=comparison, profile=profile, profile_changes=changes,
                            config_hash=config_hash(params))
    page = render(content)

    for name, text in tables.items():
        write_text(stage.out(root / rc.plot_data_dir / name), text)
    write_text(stage.out(root / rc.output), page)
    report_wall_s = stage.elapsed_s
    # The report stage's own time is the one this process measured (up to the writing of its outputs).
    timings = [StageTiming(t.stage, report_wall_s, "pipeline.report.report", "whole stage") if t.stage == "report"
               else t for t in timings]
    summary = pipeline_timings(timings, report_wall_s)
    results = findings_summary(findings)
    write_json(stage.out(metrics_root / "timings" / "pipeline.json"), summary)
    write_metrics(stage, metrics_root / "pipeline.json", results)
    return {**summary, **results}


def main() -> None:
    summary = stage_main("report", lambda: build_report(load_settings()))
    missing = summary["stages_without_wall_time"]
    print(f"report: written; recorded stage time {summary['recorded_wall_s_total']:.0f} s; "
          f"stages without a recorded time: {', '.join(missing) or 'none'}", file=sys.stderr)


if __name__ == "__main__":
    main()
