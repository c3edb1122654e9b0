"""The paper-findings table of the report: each three-valued rule on hand-made metrics with the paper's sizes."""

import pytest

from pipeline.io import metric_keys as keys
from pipeline.report.findings import (AGREES, BETTER, WORSE, best_baseline, check_findings, findings_summary,
                                      flatten, sac_against_baseline)
from pipeline.settings import group
from pipeline.settings.report import FindingsConfig

SETS = ("flap4", "flaps34", "flaps234", "flaps1234")
ENVELOPE = (30.0, 35.0, 40.0, 45.0, 50.0)


def good_run(reference_hz=8.6, airspeeds_ms=(30.0, 40.0, 50.0), envelope=ENVELOPE, sets=SETS) -> dict:
    """Metrics of a run that reproduces every finding at the paper's sizes (keys from pipeline.io.metric_keys)."""
    m = {"one_minus_cos_attenuation_db": {"H0.5m": -6.0, "H1m": -4.0, "H2.5m": -1.5},
         keys.wrbm_reduction(reference_hz, 1): 66.0, keys.wrbm_reduction(reference_hz, 2): 52.0,   # drop 14
         "harmonic_flap_saturated_fraction_2gen": 0.2,
         "rate_limit_wrbm_increase_pct": 20.0, "rate_limit_wrbm_scatter_pct": 2.0,
         "rate_limit_flap_rate_max_after_degs": 400.0, "rate_limit_cut_degs": 400.0,
         "rate_limit_wrbm_p2p_after_nm": 90.0, "rate_limit_wrbm_p2p_open_nm": 167.0,
         "sequential_max_switch_overshoot_pct": 4.0,
         keys.per_airspeed("chirp_max_attenuation_db", airspeeds_ms[0]): 18.5,
         keys.per_airspeed("chirp_max_amplification_db", max(airspeeds_ms)): 7.0,
         "high_frequency_from_hz": 2 * reference_hz}
    for u in envelope:
        m.update({keys.per_airspeed("closed_loop_stable", u): True, keys.per_airspeed("gain_margin_db", u): 8.0,
                  keys.per_airspeed("phase_margin_deg", u): 50.0,
                  keys.per_airspeed("disk_phase_margin_deg", u): 40.0})
    for i, (s, amp) in enumerate(zip(sets, (6.0, 5.0, 2.0, 1.0))):
        m[keys.per_actuator_set("max_amplification_high_frequency_db", s)] = amp
        prefix = "" if i == 0 else keys.per_actuator_set("", s)
        m[prefix + keys.limit_cycle("flap_std_deg", "max" if i == 0 else "calm_max")] = 0.1
        m[prefix + keys.limit_cycle("hf_flap_rms_deg", "max" if i == 0 else "calm_max")] = 0.05
    return flatten(m)


TUNNEL = {"exp_wrbm_reduction_pct_8p6hz_1gen": 66.0, "exp_wrbm_reduction_pct_8p6hz_2gen": 53.0}


def project_rules() -> FindingsConfig:
    """The thresholds of conf/report/default.yaml (the typed ``report.findings`` group)."""
    from pipeline.config import compose_config

    return group(compose_config().report.findings, FindingsConfig, "report.findings")


def where(**changes) -> dict:
    """The demonstrator's scope of the findings (8.6 Hz, 30/40/50 m/s, design 30 m/s, the four sets, the
    envelope grid, the project's thresholds), with ``changes``."""
    return {"reference_hz": 8.6, "airspeeds_ms": (30.0, 40.0, 50.0), "nominal_airspeed_ms": 30.0, "sets": SETS,
            "envelope_airspeeds_ms": ENVELOPE, "rules": project_rules(), **changes}


def verdicts(metrics, compare=TUNNEL, **changes):
    return {r.key: r.verdict for r in check_findings(metrics, compare, **where(**changes))}


def test_a_run_at_the_papers_sizes_agrees_on_every_row():
    rows = check_findings(good_run(), TUNNEL, **where())
    assert [r.key for r in rows] == ["P1", "P2", "P3", "P4", "P5", "P6", "margins", "limit cycles"]
    assert all(r.verdict == AGREES for r in rows), [(r.key, r.verdict, r.this_run) for r in rows]
    summary = findings_summary(rows)
    assert summary["findings_agree_count"] == 8 and summary["findings_worse_count"] == 0
    assert "drop 14.0 points" in rows[1].this_run and "saturated 20.0 %" in rows[1].this_run


@pytest.mark.parametrize("change, row, verdict", [
    ({"one_minus_cos_attenuation_db.H1m": -0.5}, "P1", WORSE),             # reduced by less than 1 dB
    ({"one_minus_cos_attenuation_db.H1m": 0.0}, "P1", WORSE),              # 0 dB is not "reduced"
    ({"one_minus_cos_attenuation_db.H2.5m": -8.0}, "P1", BETTER),          # the longest not the weakest
    ({"wrbm_reduction_pct_8p6hz_2gen": 64.0}, "P2", BETTER),               # a drop of 2 points: more authority
    ({"wrbm_reduction_pct_8p6hz_2gen": 36.0}, "P2", WORSE),                # a drop of 30 points
    ({"wrbm_reduction_pct_8p6hz_1gen": 60.0, "wrbm_reduction_pct_8p6hz_2gen": 46.0}, "P2", WORSE),  # < 65 %
    ({"rate_limit_flap_rate_max_after_degs": 250.0}, "P3", BETTER),        # the cut does not bite
    ({"rate_limit_wrbm_increase_pct": 2.5}, "P3", BETTER),                 # a rise within the scatter
    ({"rate_limit_wrbm_p2p_after_nm": 170.0}, "P3", WORSE),                # above GLA-off
    ({"sequential_max_switch_overshoot_pct": 42.0}, "P4", WORSE),
    ({"chirp_max_attenuation_db_30ms": 15.0}, "P5", WORSE),                # 15 dB against 18-19
    ({"chirp_max_attenuation_db_30ms": 23.0}, "P5", BETTER),
    ({"chirp_max_amplification_db_50ms": 0.5}, "P5", BETTER),              # no spill-over at 50 m/s
    ({"chirp_max_amplification_db_50ms": 12.0}, "P5", WORSE),
    ({"set_flaps1234_max_amplification_high_frequency_db": 8.0}, "P6", WORSE),
    ({f"set_{s}_max_amplification_high_frequency_db": -1.0 for s in SETS}, "P6", BETTER),
    ({"phase_margin_deg_45ms": 30.0}, "margins", WORSE),
    ({"gain_margin_db_35ms": 3.0}, "margins", WORSE),
    ({"closed_loop_stable_50ms": False, "phase_margin_deg_50ms": None, "gain_margin_db_50ms": None}, "margins",
     WORSE),
    ({"limit_cycle_flap_std_deg_max": 2.3}, "limit cycles", WORSE),
    ({"set_flaps34_limit_cycle_hf_flap_rms_deg_calm_max": 0.4}, "limit cycles", WORSE),
])
def test_each_rule_against_the_papers_numbers(change, row, verdict):
    got = verdicts({**good_run(), **change})
    assert got.pop(row) == verdict
    assert all(v == AGREES for v in got.values()), got


def test_an_unstable_loop_is_reported_as_unstable_not_with_a_margin():
    rows = {r.key: r for r in check_findings({**good_run(), "closed_loop_stable_40ms": False,
                                              "phase_margin_deg_40ms": None}, TUNNEL, **where())}
    assert "40ms unstable" in rows["margins"].this_run


def test_the_tunnel_drop_counts_for_p2_and_missing_metrics_say_so():
    inverted = {"exp_wrbm_reduction_pct_8p6hz_1gen": 83.7, "exp_wrbm_reduction_pct_8p6hz_2gen": 86.0}
    assert verdicts(good_run(), inverted)["P2"] == BETTER      # no drop in the tunnel: differs
    rows = {r.key: r for r in check_findings({}, **where())}
    assert all(r.verdict is None and r.agrees is None for r in rows.values()) and "missing" in rows["P3"].this_run


def test_thresholds_come_from_the_config():
    """The rules are the typed ``report.findings`` group, nothing else: a stricter P1 in the config turns the
    same run's P1 worse."""
    import dataclasses

    rules = project_rules()
    assert rules.p1_min_reduction_db == 1.0 and list(rules.p5_paper_attenuation_db) == [18.0, 19.0]
    strict = dataclasses.replace(rules, p1_min_reduction_db=5.0)
    assert verdicts(good_run())["P1"] == AGREES
    assert verdicts(good_run(), rules=strict)["P1"] == WORSE   # -1.5 dB at H = 2.5 m is not 5 dB


def test_best_baseline_is_the_stable_one_with_the_largest_reduction():
    controllers = {
        "flap4": {"family": "sac", "actuator_set": "flap4", "wrbm_reduction_pct_8p6hz_1gen": 84.0,
                  "closed_loop_stable_all_airspeeds": True},
        "lqg_flap4": {"family": "lqg", "actuator_set": "flap4", "wrbm_reduction_pct_8p6hz_1gen": 90.0,
                      "closed_loop_stable_all_airspeeds": False},
        "static_flap4": {"family": "static", "actuator_set": "flap4", "wrbm_reduction_pct_8p6hz_1gen": 85.0,
                         "closed_loop_stable_all_airspeeds": True},
        "static_flaps34": {"family": "static", "actuator_set": "flaps34", "wrbm_reduction_pct_8p6hz_1gen": 95.0,
                           "closed_loop_stable_all_airspeeds": True},
    }
    assert best_baseline(controllers, "flap4", 8.6) == "static_flap4"
    scope = where()
    del scope["reference_hz"], scope["sets"]
    name, sac, base = sac_against_baseline(controllers, "flap4", 8.6, **scope)
    assert name == "static_flap4" and len(sac) == len(base) == 8
    assert best_baseline(controllers, "flaps234", 8.6) is None


@pytest.mark.parametrize("reference_hz, airspeeds_ms", [(8.6, (30.0, 40.0, 50.0)), (7.9, (120.0, 137.5))])
def test_another_wing_gets_its_own_keys(reference_hz, airspeeds_ms):
    compare = {keys.wrbm_reduction(reference_hz, 1, source="exp"): 66.0,
               keys.wrbm_reduction(reference_hz, 2, source="exp"): 53.0}
    rows = check_findings(good_run(reference_hz, airspeeds_ms, airspeeds_ms), compare,
                          **where(reference_hz=reference_hz, airspeeds_ms=airspeeds_ms,
                                  nominal_airspeed_ms=airspeeds_ms[0], envelope_airspeeds_ms=None))
    assert all(r.verdict == AGREES for r in rows), [(r.key, r.verdict, r.this_run) for r in rows]
