"""The paper-findings table of the report: each rule on hand-made metrics, and on the committed run's metrics."""

import pytest

from pipeline.report.findings import check_findings, findings_summary, flatten


def good_run() -> dict:
    """Metrics of a run that reproduces every finding."""
    m = {"one_minus_cos_attenuation_db": {"H0.5m": -6.0, "H1m": -4.0, "H2.5m": -1.0},
         "wrbm_reduction_pct_8p6hz_1gen": 70.0, "wrbm_reduction_pct_8p6hz_2gen": 55.0,
         "rate_limit_wrbm_increase_pct": 40.0, "rate_limit_wrbm_p2p_after_nm": 70.0,
         "rate_limit_wrbm_p2p_open_nm": 167.0, "sequential_max_switch_overshoot_pct": 4.0,
         "chirp_max_attenuation_db_30ms": 18.5}
    for u in ("30ms", "40ms", "50ms"):
        m.update({f"chirp_max_amplification_db_{u}": 3.0, f"gain_margin_db_{u}": 8.0, f"phase_margin_deg_{u}": 50.0})
    for s, amp in zip(("flap4", "flaps34", "flaps234", "flaps1234"), (6.0, 5.0, 2.0, 1.0)):
        m[f"set_{s}_max_amplification_db"] = amp
        m["calm_air_flap_std_deg_nonlinear" + ("" if s == "flap4" else f"_{s}")] = 0.2
    return flatten(m)


def test_a_run_that_reproduces_the_paper_agrees_on_every_row():
    rows = check_findings(good_run(), {"exp_wrbm_reduction_pct_8p6hz_1gen": 66.0,
                                       "exp_wrbm_reduction_pct_8p6hz_2gen": 52.0})
    assert [r.key for r in rows] == ["P1", "P2", "P3", "P4", "P5", "P6", "margins", "calm air"]
    assert all(r.agrees is True for r in rows), [(r.key, r.this_run) for r in rows if not r.agrees]
    assert findings_summary(rows)["findings_agree_count"] == 8


@pytest.mark.parametrize("change, row", [
    ({"one_minus_cos_attenuation_db.H1m": 0.4}, "P1"),
    ({"wrbm_reduction_pct_8p6hz_2gen": 72.0}, "P2"),          # no drop with two generators
    ({"wrbm_reduction_pct_8p6hz_1gen": 60.0, "wrbm_reduction_pct_8p6hz_2gen": 50.0}, "P2"),  # below 65 %
    ({"rate_limit_wrbm_increase_pct": -36.0}, "P3"),
    ({"rate_limit_wrbm_p2p_after_nm": 170.0}, "P3"),            # above GLA-off
    ({"sequential_max_switch_overshoot_pct": 42.0}, "P4"),
    ({"chirp_max_amplification_db_50ms": 9.0}, "P5"),
    ({"chirp_max_attenuation_db_30ms": 12.0}, "P5"),
    ({"set_flaps1234_max_amplification_db": 8.0}, "P6"),
    ({"phase_margin_deg_50ms": 30.0}, "margins"),
    ({"gain_margin_db_40ms": 3.0}, "margins"),
    ({"calm_air_flap_std_deg_nonlinear_flaps34": 3.8}, "calm air"),
])
def test_each_rule_fails_on_the_run_that_breaks_it(change, row):
    metrics = {**good_run(), **change}
    verdicts = {r.key: r.agrees for r in check_findings(metrics)}
    assert verdicts.pop(row) is False
    assert all(verdicts.values())


def test_the_tunnel_trend_counts_for_p2_and_missing_metrics_say_so():
    inverted = {"exp_wrbm_reduction_pct_8p6hz_1gen": 83.7, "exp_wrbm_reduction_pct_8p6hz_2gen": 86.0}
    assert {r.key: r.agrees for r in check_findings(good_run(), inverted)}["P2"] is False
    rows = {r.key: r for r in check_findings({})}
    assert all(r.agrees is None for r in rows.values()) and "missing" in rows["P3"].this_run


def test_best_baseline_is_the_stable_one_with_the_largest_reduction():
    from pipeline.report.findings import best_baseline, sac_against_baseline

    controllers = {
        "flap4": {"family": "sac", "actuator_set": "flap4", "wrbm_reduction_pct_8p6hz_1gen": 84.0,
                  "closed_loop_stable_all_airspeeds": True},
        "lqg_flap4": {"family": "lqg", "actuator_set": "flap4", "wrbm_reduction_pct_8p6hz_1gen": 90.0,
                      "closed_loop_stable_all_airspeeds": False},
        "static_flap4": {"family": "static", "actuator_set": "flap4", "wrbm_reduction_pct_8p6hz_1gen": 85.0,
                         "closed_loop_stable_all_airspeeds": True},
        "damper_flap4": {"family": "damper", "actuator_set": "flap4", "wrbm_reduction_pct_8p6hz_1gen": 60.0,
                         "closed_loop_stable_all_airspeeds": True},
        "static_flaps34": {"family": "static", "actuator_set": "flaps34", "wrbm_reduction_pct_8p6hz_1gen": 95.0,
                           "closed_loop_stable_all_airspeeds": True},
    }
    assert best_baseline(controllers, "flap4") == "static_flap4"
    name, sac, base = sac_against_baseline(controllers)
    assert name == "static_flap4" and len(sac) == len(base) == 8
    assert best_baseline(controllers, "flaps234") is None
