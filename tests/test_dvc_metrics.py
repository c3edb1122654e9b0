"""DVC metrics are headline numbers: no key DVC reserves, the per-controller detail in data files."""

from __future__ import annotations

from types import SimpleNamespace

from pipeline.config import compose_config
from pipeline.io.headline import select


def _keys(value, prefix=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield f"{prefix}{k}"
            yield from _keys(v, f"{prefix}{k}.")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _keys(v, f"{prefix}{i}.")


def test_identification_metrics_have_no_key_named_error():
    """DVC reserves "error" in metrics files (`dvc metrics show` then says it failed to load them)."""
    from pipeline.actuators.identify_outputs import METRIC_PARAMETERS, accuracy_metrics

    params = {key: 0.01 for _, key, _, _ in METRIC_PARAMETERS}
    result = SimpleNamespace(params=params, diagnostics={"frf_delay_s": 0.005, "hall_gain": 1.0})
    truth = {key: 0.011 for key in params} | {"hall_gain": 1.0}
    metrics = accuracy_metrics(result, truth, compose_config().identify.acceptance)
    names = {k.rsplit(".", 1)[-1] for k in _keys(metrics)}
    assert "error" not in names
    assert abs(metrics["dead_time_s"]["identified_minus_true"] + 0.001) < 1e-12


def test_the_default_report_table_needs_only_headline_keys():
    """Every key the report's controller table shows survives the cut of metrics/controllers.json."""
    from pipeline.comparison.stage import HEADLINE_ENTRY_KEYS

    from pipeline.io.metric_keys import KeyContext
    from pipeline.report.controller_table import table_columns

    cfg = compose_config()
    context = KeyContext(8.6, tuple(cfg.flow.airspeeds_ms), float(cfg.flow.airspeed_ms))   # the keys are templates
    shown = {k for column in table_columns(cfg.report.controller_table, context) for k in column.keys}
    entry = {k: 1.0 for k in shown} | {"chirp_max_attenuation_frequency_hz_30ms": 9.0, "verification_detail": {}}
    kept = select(entry, HEADLINE_ENTRY_KEYS)
    assert set(kept) == shown


def test_select_keeps_the_named_paths():
    summary = {"controllers": {"a": {"x_30ms": 1, "x_40ms": 2, "y": 3, "design": {"wall_time_s": 4, "n": 5},
                                     "linear": [{"airspeed_ms": 30, "z": 1}, {"airspeed_ms": 40, "z": 2}]}}}
    spec = {"controllers": {"*": {r"x_\w+ms": True, "design": ["wall_time_s"], "linear": {"*": ["airspeed_ms"]}}}}
    assert select(summary, spec) == {"controllers": {"a": {"x_30ms": 1, "x_40ms": 2, "design": {"wall_time_s": 4},
                                                           "linear": [{"airspeed_ms": 30}, {"airspeed_ms": 40}]}}}
