"""The paper's findings, checked on this run: one row per finding, "paper | this run | agrees".

The paper's closed-loop conclusions (P1-P6 of the design notes) and the deployment checks a control engineer
asks for are rules over the metrics of the ``verify`` and ``compare`` stages, each three-valued: the run agrees
with the paper's numbers (within the rule's tolerance, ``report.findings``), or differs, better or worse. Each rule is written here once,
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
from pipeline.settings.report import FindingsConfig

AGREES, BETTER, WORSE = "agrees", "differs, better than the paper", "differs, worse"
VERDICTS = (AGREES, BETTER, WORSE)
"""A finding agrees with the paper's within the rule's tolerance, or differs from it, better or worse."""


@dataclass(frozen=True)
class Finding:
    """One checked finding: ``verdict`` one of :data:`VERDICTS`, or None where a metric it needs is missing."""

    key: str            # short id, e.g. "P1"
    finding: str        # what the paper found (or the deployment requirement)
    paper: str          # the paper's numbers, as published
    this_run: str       # this run's numbers, formatted
    verdict: str | None

    @property
    def agrees(self) -> bool | None:
        """True where the verdict is "agrees", False where it differs (better or worse), None if not measured."""
        return None if self.verdict is None else self.verdict == AGREES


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


def _compare(value: float, low: float, high: float, larger_is_better: bool = True) -> str:
    """A number against the paper's range ``[low, high]``: agrees inside, else better or worse."""
    if low <= value <= high:
        return AGREES
    return BETTER if (value > high) == larger_is_better else WORSE


def _combine(*verdicts: str | None) -> str | None:
    """The verdict of a finding with several parts: worse if any part is, better if any is and none worse."""
    if any(v is None for v in verdicts):
        return None
    if WORSE in verdicts:
        return WORSE
    return BETTER if BETTER in verdicts else AGREES


def check_findings(verify: Mapping, compare: Mapping | None = None, *, reference_hz: float,
                   airspeeds_ms: Sequence[float], nominal_airspeed_ms: float, sets: Sequence[str],
                   rules: FindingsConfig, envelope_airspeeds_ms: Sequence[float] | None = None) -> list[Finding]:
    """Every finding of the paper and every deployment check on the ``verify`` (and ``compare``) metrics.

    ``verify``, ``compare``: flat metrics (see :func:`flatten`); ``reference_hz``: the run's reference frequency
    [Hz]; ``airspeeds_ms``: the verification airspeeds [m/s], ``nominal_airspeed_ms`` the design one; ``sets``:
    the actuator sets from one flap to four, in that order (the first is the nominal one);
    ``envelope_airspeeds_ms``: the airspeed grid of the deployment checks (default: ``airspeeds_ms``);
    ``rules``: the thresholds beside the paper's numbers (the typed ``report.findings`` group). Nothing here has
    a default: the wing, its airspeeds, its actuator sets and the thresholds are the run's, from its config.
    """
    compare = compare or {}
    r = rules
    envelope = list(envelope_airspeeds_ms or airspeeds_ms)
    nominal_airspeed = keys.airspeed_tag(nominal_airspeed_ms)
    rows = []
    v = lambda key: _value(verify, key)  # noqa: E731

    # P1: every 1-cos gust length reduced by >= p1_min_reduction_db, the longest the least
    one_cos = {k.split(".", 1)[1]: _value(verify, k) for k in verify if k.startswith("one_minus_cos_attenuation_db.")}
    lengths = sorted(one_cos, key=keys.gradient_of_label)
    verdict = None
    if lengths and None not in one_cos.values():
        att = [one_cos[h] for h in lengths]
        if any(db > -r.p1_min_reduction_db for db in att):
            verdict = WORSE
        else:
            # the paper: weakest at the longest gust; a longest gust reduced as much as the others is better
            verdict = AGREES if att[-1] >= max(att[:-1], default=att[-1]) else BETTER
    rows.append(Finding("P1", f"1-cos gusts H = 0.5 ... 2.5 m: every gust reduced by >= {r.p1_min_reduction_db:g} dB, "
                        "the longest the least", "all H reduced, weakest at H = 2.5 m",
                        ", ".join(f"{h} {_fmt(one_cos[h], ' dB')}" for h in lengths) or "missing", verdict))

    # P2: finite authority -- the reduction drops from one to two generators by about the paper's 14 points
    paper_drop = r.p2_paper_reduction_pct[0] - r.p2_paper_reduction_pct[1]
    r1, r2 = v(keys.wrbm_reduction(reference_hz, 1)), v(keys.wrbm_reduction(reference_hz, 2))
    e1, e2 = (_value(compare, keys.wrbm_reduction(reference_hz, g, source="exp")) for g in (1, 2))
    saturated = v(keys.per_generators("harmonic_flap_saturated_fraction", 2))

    def drop_verdict(one, two):
        if None in (one, two):
            return None
        if one < r.p2_min_reduction_pct:
            return WORSE
        # a smaller drop (more authority left) is better than the paper, a larger one worse
        return _compare(-(one - two), -(paper_drop + r.p2_drop_tolerance_points),
                        -(paper_drop - r.p2_drop_tolerance_points))

    sim_verdict, tunnel_verdict = drop_verdict(r1, r2), drop_verdict(e1, e2)
    drop = lambda a, b: "missing" if None in (a, b) else f"{a - b:.1f} points"  # noqa: E731
    rows.append(Finding("P2", "harmonic gust at the reference frequency: the reduction drops from one to two gust "
                        f"generators (finite flap authority), by {paper_drop:g} +- {r.p2_drop_tolerance_points:g} "
                        f"points, one generator >= {r.p2_min_reduction_pct:g} %",
                        f"{r.p2_paper_reduction_pct[0]:g} % -> {r.p2_paper_reduction_pct[1]:g} % "
                        f"(drop {paper_drop:g} points)",
                        f"simulation {_with_interval(verify, keys.wrbm_reduction(reference_hz, 1), ' %')} -> "
                        f"{_fmt(r2, ' %')} (drop {drop(r1, r2)}; flap saturated {_fmt(None if saturated is None else 100 * saturated, ' %')} "
                        f"of the time with two generators); tunnel {_fmt(e1, ' %')} -> {_fmt(e2, ' %')} "
                        f"(drop {drop(e1, e2)})",
                        _combine(sim_verdict, tunnel_verdict) if tunnel_verdict is not None else sim_verdict))

    # P3: the cut bites (the flap rate reaches the new limit) and WRBM rises beyond the scatter, below GLA-off
    inc, after, off = (v(k) for k in ("rate_limit_wrbm_increase_pct", "rate_limit_wrbm_p2p_after_nm",
                                      "rate_limit_wrbm_p2p_open_nm"))
    scatter, rate_after, cut = (v(k) for k in ("rate_limit_wrbm_scatter_pct", "rate_limit_flap_rate_max_after_degs",
                                               "rate_limit_cut_degs"))
    verdict = None
    if None not in (inc, after, off, scatter, rate_after, cut):
        bites = rate_after >= r.p3_rate_reach_fraction * cut
        rises = inc > r.p3_scatter_factor * scatter
        verdict = WORSE if after >= off else AGREES if bites and rises else BETTER
    rows.append(Finding("P3", "flap rate limit cut to 400 deg/s: the cut bites (flap rate reaches it) and the "
                        f"WRBM rises by more than {r.p3_scatter_factor:g} x its cycle-to-cycle scatter, below GLA-off",
                        "WRBM rises, below GLA-off",
                        f"{_fmt(inc, ' %')} (scatter {_fmt(scatter, ' %')}; {_fmt(after, ' N m')} vs GLA-off "
                        f"{_fmt(off, ' N m')}; flap rate after the cut {_fmt(rate_after, ' deg/s', 0)} of "
                        f"{_fmt(cut, ' deg/s', 0)})", verdict))

    # P4: sequential activation without visible transient growth
    over = v("sequential_max_switch_overshoot_pct")
    rows.append(Finding("P4", "sequential activation 4 -> 34 -> 234 -> 1234: no visible transient growth "
                        f"(overshoot <= {r.p4_max_overshoot_pct:g} %)",
                        "none visible", f"max switching overshoot {_fmt(over, ' %')}",
                        None if over is None else AGREES if over <= r.p4_max_overshoot_pct else WORSE))

    # P5: attenuation at the design airspeed against 18-19 dB; spill-over at the highest airspeed against ~7 dB
    att = v(keys.per_airspeed("chirp_max_attenuation_db", nominal_airspeed_ms))
    top = max(airspeeds_ms)
    spill = v(keys.per_airspeed("chirp_max_amplification_db", top))
    spill_f = v(keys.per_airspeed("chirp_max_amplification_frequency_hz", top))
    lo, hi = r.p5_paper_attenuation_db
    att_verdict = None if att is None else _compare(att, lo - r.p5_attenuation_tolerance_db,
                                                     hi + r.p5_attenuation_tolerance_db)
    spill_verdict = None if spill is None else _compare(
        spill, r.p5_paper_spillover_db - r.p5_spillover_tolerance_db,
        r.p5_paper_spillover_db + r.p5_spillover_tolerance_db, larger_is_better=False)
    rows.append(Finding("P5", f"chirp at {' / '.join(f'{u:g}' for u in airspeeds_ms)} m/s: attenuation at the "
                        "design speed, spill-over at the highest",
                        f"{lo:g}-{hi:g} dB at {nominal_airspeed}; ~{r.p5_paper_spillover_db:g} dB spill-over at "
                        f"{keys.airspeed_tag(top)} (12-13 Hz)",
                        f"{_fmt(att, ' dB')} at {nominal_airspeed}; {_fmt(spill, ' dB')} at "
                        f"{keys.airspeed_tag(top)} ({_fmt(spill_f, ' Hz')})", _combine(att_verdict, spill_verdict)))

    # P6: three and four flaps reduce the high-frequency amplification of one and two
    high = {s: v(keys.per_actuator_set("max_amplification_high_frequency_db", s)) for s in sets}
    f_high = v("high_frequency_from_hz")
    few, many = [high[s] for s in sets[:2]], [high[s] for s in sets[2:]]
    verdict = None
    if few and many and None not in few + many:
        if max(few + many) <= 0.0:
            verdict = BETTER       # no set amplifies at high frequency: nothing for more flaps to reduce
        else:
            verdict = AGREES if max(many) < min(few) else WORSE
    rows.append(Finding("P6", "actuator sets: three and four flaps lower the high-frequency amplification (above "
                        f"{_fmt(f_high, ' Hz')}) of one and two", "3 and 4 flaps below 1 and 2",
                        ", ".join(f"{s} {_fmt(a, ' dB')}" for s, a in high.items()), verdict))

    # Deployment: margins of the implementation loop at every airspeed of the envelope grid
    tags = [keys.airspeed_tag(u) for u in envelope]
    stable = [verify.get(keys.per_airspeed("closed_loop_stable", u)) for u in envelope]
    gms = [v(keys.per_airspeed("gain_margin_db", u)) for u in envelope]
    pms = [v(keys.per_airspeed("phase_margin_deg", u)) for u in envelope]
    disks = [v(keys.per_airspeed("disk_phase_margin_deg", u)) for u in envelope]
    verdict = None
    if None not in stable:
        if not all(stable):
            verdict = WORSE
        elif None not in pms:
            verdict = AGREES if all(g is None or g >= r.gain_margin_min_db for g in gms) and \
                all(p >= r.phase_margin_min_deg for p in pms) else WORSE

    def margin_text(tag, ok, g, p, d):
        if ok is False:
            return f"{tag} unstable"
        return f"{tag} GM {'inf' if g is None else f'{g:.1f}'} dB PM {_fmt(p, ' deg')} (disk {_fmt(d, ' deg')})"

    rows.append(Finding("margins", "implementation loop (identified actuators, delays) at every airspeed of the "
                        f"envelope: stable, GM >= {r.gain_margin_min_db:g} dB, PM >= {r.phase_margin_min_deg:g} deg "
                        "(MIL-F-9490D)", "(deployed without retuning)",
                        "; ".join(margin_text(*row) for row in zip(tags, stable, gms, pms, disks)), verdict))

    # Deployment: no limit cycle in any probe, every set
    values = {s: (v(("" if i == 0 else keys.per_actuator_set("", s)) + keys.limit_cycle("flap_std_deg", "max" if i == 0 else "calm_max")),
                  v(("" if i == 0 else keys.per_actuator_set("", s)) + keys.limit_cycle("hf_flap_rms_deg", "max" if i == 0 else "calm_max")))
              for i, s in enumerate(sets)}
    flat = [x for pair in values.values() for x in pair]
    verdict = None if None in flat or not flat else AGREES if all(
        std <= r.limit_cycle_flap_std_max_deg and hf <= r.limit_cycle_hf_flap_rms_max_deg
        for std, hf in values.values()) else WORSE
    rows.append(Finding("limit cycles", "calm air with 1 m/s^2 noise over the envelope, chirp and 1-cos tails: flap "
                        f"std <= {r.limit_cycle_flap_std_max_deg:g} deg, RMS above twice the reference frequency <= "
                        f"{r.limit_cycle_hf_flap_rms_max_deg:g} deg, every set", "small flap signals",
                        ", ".join(f"{s} {_fmt(a, ' deg', 2)} / {_fmt(b, ' deg', 2)}" for s, (a, b) in values.items()),
                        verdict))
    return rows


def findings_summary(rows: Sequence[Finding]) -> dict:
    """For metrics/pipeline.json: ``findings_agree.<key>`` (True/False/None), ``findings_verdict.<key>`` (one of
    :data:`VERDICTS` or None) and the counts per verdict."""
    return {"findings_agree": {row.key: row.agrees for row in rows},
            "findings_verdict": {row.key: row.verdict for row in rows},
            "findings_agree_count": sum(row.verdict == AGREES for row in rows),
            "findings_better_count": sum(row.verdict == BETTER for row in rows),
            "findings_worse_count": sum(row.verdict == WORSE for row in rows), "findings_count": len(rows)}


def best_baseline(controllers: Mapping[str, Mapping], actuator_set: str, reference_hz: float) -> str | None:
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


def sac_against_baseline(controllers: Mapping[str, Mapping], actuator_set: str, reference_hz: float,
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
