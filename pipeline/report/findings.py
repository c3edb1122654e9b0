"""The paper's findings, checked on this run: one row per finding, "paper | this run | agrees".

The paper's closed-loop conclusions (P1-P6 of the design notes) and the deployment checks a control engineer
asks for are rules over the metrics of the ``verify`` and ``compare`` stages. Each rule is written here once,
as a small pure function of a flat metrics mapping, so the report, its check and the tests read the same
verdict. A row whose metrics are missing says so (``agrees = None``) instead of guessing.

Every key is built by :mod:`pipeline.io.metric_keys` (the stages write them with it) from the reference
frequency of the wing in use (e.g. 8.6 Hz) and the verification airspeeds, so another wing gets its own rows and a
change of the key grammar cannot leave this table reading keys nobody writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

from pipeline.io import metric_keys as keys

PHASE_MARGIN_MIN_DEG = 45.0
GAIN_MARGIN_MIN_DB = 6.0
"""MIL-F-9490D's usual margins for a flight-control loop."""
CALM_AIR_FLAP_STD_MAX_DEG = 0.5
OVERSHOOT_MAX_PCT = 10.0
AMPLIFICATION_MAX_DB = 7.0
ATTENUATION_MIN_DB = 15.0
REDUCTION_MIN_PCT = 65.0


@dataclass(frozen=True)
class Finding:
    """One checked finding: ``agrees`` is True/False, or None where a metric it needs is missing."""

    key: str            # short id, e.g. "P1"
    finding: str        # what the paper found (or the deployment requirement)
    paper: str          # the paper's numbers, as published
    this_run: str       # this run's numbers, formatted
    agrees: bool | None


def _value(metrics: Mapping, key: str) -> float | None:
    value = metrics.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


def _fmt(value: float | None, unit: str = "", digits: int = 1) -> str:
    return "missing" if value is None else f"{value:.{digits}f}{unit}"


def _with_interval(metrics: Mapping, key: str, unit: str, digits: int = 1) -> str:
    """``value`` plus the seed median and 95 % interval where the seed statistics ``seeds.<key>.*`` exist."""
    text = _fmt(_value(metrics, key), unit, digits)
    median, low, high = (_value(metrics, f"seeds.{key}.{part}") for part in ("median", "ci_low", "ci_high"))
    if median is not None and low is not None and high is not None:
        text += f" (seeds: median {median:.{digits}f}, 95 % CI [{low:.{digits}f}, {high:.{digits}f}])"
    return text


def flatten(tree: Mapping, prefix: str = "") -> dict:
    """Nested metrics as one mapping with dotted keys (``{"a": {"b": 1}} -> {"a.b": 1}``)."""
    flat = {}
    for name, value in tree.items():
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{prefix}{name}."))
        else:
            flat[f"{prefix}{name}"] = value
    return flat


def _all(values: Sequence[float | None], test: Callable[[float], bool]) -> bool | None:
    return None if any(v is None for v in values) or not values else all(test(v) for v in values)


def check_findings(verify: Mapping, compare: Mapping | None = None, reference_hz: float = 8.6,
                   airspeeds_ms: Sequence[float] = (30.0, 40.0, 50.0), nominal_airspeed_ms: float = 30.0,
                   sets: Sequence[str] = ("flap4", "flaps34", "flaps234", "flaps1234")) -> list[Finding]:
    """Every finding of the paper and every deployment check on the ``verify`` (and ``compare``) metrics.

    ``verify``, ``compare``: flat metrics (see :func:`flatten`); ``reference_hz``: the run's reference frequency
    [Hz]; ``airspeeds_ms``: the verification airspeeds [m/s], ``nominal_airspeed_ms`` the design one; ``sets``:
    the actuator sets from one flap to four, in that order (the first is the nominal one).
    """
    compare = compare or {}
    airspeeds = [keys.airspeed_tag(u) for u in airspeeds_ms]   # as the rows print them
    nominal_airspeed = keys.airspeed_tag(nominal_airspeed_ms)
    rows = []
    v = lambda key: _value(verify, key)  # noqa: E731

    # P1: every 1-cos gust length reduced, the longest the least
    one_cos = {k.split(".", 1)[1]: _value(verify, k) for k in verify if k.startswith("one_minus_cos_attenuation_db.")}
    lengths = sorted(one_cos, key=lambda h: float(h.removeprefix("H").removesuffix("m")))
    agrees = _all(list(one_cos.values()), lambda db: db <= 0.0)
    rows.append(Finding("P1", "1-cos gusts H = 0.5 ... 2.5 m: every gust length reduced, the longest the least",
                        "all H reduced, weakest at H = 2.5 m",
                        ", ".join(f"{h} {_fmt(one_cos[h], ' dB')}" for h in lengths) or "missing", agrees))

    # P2: finite authority -- a lower relative reduction with two gust generators than with one
    r1, r2 = v(keys.wrbm_reduction(reference_hz, 1)), v(keys.wrbm_reduction(reference_hz, 2))
    e1, e2 = (_value(compare, keys.wrbm_reduction(reference_hz, g, source="exp")) for g in (1, 2))
    sim_ok = None if None in (r1, r2) else r2 < r1 and r1 >= REDUCTION_MIN_PCT
    tunnel_ok = None if None in (e1, e2) else e2 < e1
    rows.append(Finding("P2", "harmonic gust at the reference frequency: the reduction drops from one to "
                        "two gust generators (finite flap authority)", "65 % -> 51 %",
                        f"simulation {_with_interval(verify, keys.wrbm_reduction(reference_hz, 1), ' %')} -> "
                        f"{_fmt(r2, ' %')}; tunnel {_fmt(e1, ' %')} -> {_fmt(e2, ' %')}",
                        None if sim_ok is None else sim_ok and tunnel_ok is not False))

    # P3: a cut of the flap rate limit raises the WRBM, which stays below GLA-off
    inc, after, off = (v(k) for k in ("rate_limit_wrbm_increase_pct", "rate_limit_wrbm_p2p_after_nm",
                                      "rate_limit_wrbm_p2p_open_nm"))
    rows.append(Finding("P3", "flap rate limit cut to 400 deg/s: the WRBM rises and stays below GLA-off",
                        "WRBM rises, below GLA-off",
                        f"{_fmt(inc, ' %')} ({_fmt(after, ' N m')} vs GLA-off {_fmt(off, ' N m')})",
                        None if None in (inc, after, off) else inc > 0.0 and after < off))

    # P4: sequential activation without visible transient growth
    over = v("sequential_max_switch_overshoot_pct")
    rows.append(Finding("P4", "sequential activation 4 -> 34 -> 234 -> 1234: no visible transient growth",
                        "none visible", f"max switching overshoot {_fmt(over, ' %')}",
                        None if over is None else over <= OVERSHOOT_MAX_PCT))

    # P5: attenuation at the design airspeed, no spill-over off design
    att = v(keys.per_airspeed("chirp_max_attenuation_db", nominal_airspeed_ms))
    amps = [v(keys.per_airspeed("chirp_max_amplification_db", u)) for u in airspeeds_ms]
    rows.append(Finding("P5", "chirp at 30/40/50 m/s: strong attenuation at the design speed, no spill-over",
                        "18-19 dB at 30 m/s; ~7 dB spill-over at 50 m/s (12-13 Hz)",
                        f"{_fmt(att, ' dB')} at {nominal_airspeed}; amplification " +
                        ", ".join(f"{u} {_fmt(a, ' dB')}" for u, a in zip(airspeeds, amps)),
                        None if att is None or None in amps else
                        att >= ATTENUATION_MIN_DB and all(a <= AMPLIFICATION_MAX_DB for a in amps)))

    # P6: three and four flaps reduce the high-frequency amplification of one and two
    amp_set = {s: v(keys.per_actuator_set("max_amplification_db", s)) for s in sets}
    few, many = [amp_set[s] for s in sets[:2]], [amp_set[s] for s in sets[2:]]
    rows.append(Finding("P6", "actuator sets: three and four flaps lower the high-frequency amplification of one "
                        "and two", "3 and 4 flaps below 1 and 2",
                        ", ".join(f"{s} {_fmt(a, ' dB')}" for s, a in amp_set.items()),
                        None if None in few + many or not few or not many else max(many) <= max(few)))

    # Deployment: margins of the linearised loop at every airspeed
    gms = [v(keys.per_airspeed("gain_margin_db", u)) for u in airspeeds_ms]
    pms = [v(keys.per_airspeed("phase_margin_deg", u)) for u in airspeeds_ms]
    rows.append(Finding("margins", "linearised loop at every airspeed: GM >= 6 dB, PM >= 45 deg (MIL-F-9490D)",
                        "(deployed without retuning)",
                        "; ".join(f"{u} GM {_fmt(g, ' dB')} PM {_fmt(p, ' deg')}" for u, g, p in zip(airspeeds, gms, pms)),
                        None if None in gms + pms else
                        all(g >= GAIN_MARGIN_MIN_DB for g in gms) and all(p >= PHASE_MARGIN_MIN_DEG for p in pms)))

    # Deployment: calm air with sensor noise
    stds = {s: v(keys.calm_air("flap_std_deg", "nonlinear", None if i == 0 else s)) for i, s in enumerate(sets)}
    rows.append(Finding("calm air", "calm air with 1 m/s^2 accelerometer noise: flap std <= 0.5 deg, every set",
                        "small flap signals",
                        ", ".join(f"{s} {_fmt(x, ' deg', 2)}" for s, x in stds.items()),
                        _all(list(stds.values()), lambda x: x <= CALM_AIR_FLAP_STD_MAX_DEG)))
    return rows


def findings_summary(rows: Sequence[Finding]) -> dict:
    """For metrics/pipeline.json: ``findings_agree.<key>`` (True/False/None) and the count that agree."""
    return {"findings_agree": {row.key: row.agrees for row in rows},
            "findings_agree_count": sum(row.agrees is True for row in rows), "findings_count": len(rows)}


def best_baseline(controllers: Mapping[str, Mapping], actuator_set: str, reference_hz: float = 8.6) -> str | None:
    """The model-based controller of ``actuator_set`` with the largest nonlinear-plant WRBM reduction (one
    generator) among those stable at every airspeed; None when there is none. ``controllers``: the
    ``controllers`` stage's per-controller metrics (name -> metrics with ``family``, ``actuator_set``, ...)."""
    best, best_value = None, -math.inf
    for name, entry in controllers.items():
        if entry.get("family") == "sac" or entry.get("actuator_set") != actuator_set:
            continue
        value = _value(entry, keys.wrbm_reduction(reference_hz, 1))
        if entry.get("closed_loop_stable_all_airspeeds") and value is not None and value > best_value:
            best, best_value = name, value
    return best


def sac_against_baseline(controllers: Mapping[str, Mapping], actuator_set: str = "flap4", reference_hz: float = 8.6,
                         **kwargs) -> tuple[str | None, list[Finding], list[Finding]]:
    """The findings of the SAC policy of ``actuator_set`` and of the best baseline on the same scenarios and seeds
    (the ``controllers`` stage): ``(baseline name, SAC rows, baseline rows)``. Rows the stage does not measure for
    every controller (rate-limit cut, switching, actuator sets) come out as not measured for both."""
    name = best_baseline(controllers, actuator_set, reference_hz)

    def rows(entry: Mapping) -> list[Finding]:
        flat = flatten(entry)
        tunnel = {keys.wrbm_reduction(reference_hz, g, source="exp"):
                  flat.get(keys.wrbm_reduction(reference_hz, g, source="tunnel"))
                  for g in (1, 2)}  # the stage's virtual-tunnel runs of every controller
        return check_findings(flat, tunnel, reference_hz=reference_hz, sets=(actuator_set,), **kwargs)

    return name, rows(controllers.get(actuator_set, {})), rows(controllers[name]) if name else []
