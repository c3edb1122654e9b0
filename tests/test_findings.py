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


class _Recording(dict):
    """A metrics mapping that records every key looked up."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.read = set()

    def get(self, key, default=None):
        self.read.add(key)
        return super().get(key, default)

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)


PLAIN_NAMES = {"rate_limit_wrbm_increase_pct", "rate_limit_wrbm_p2p_after_nm", "rate_limit_wrbm_p2p_open_nm",
               "sequential_max_switch_overshoot_pct"}
"""Keys without a frequency, airspeed or actuator set in them (one spelling, written once by the stage)."""


def _built_keys(reference_hz, airspeeds_ms, sets):
    """Every key the findings may read, as :mod:`pipeline.io.metric_keys` builds it for this run."""
    from pipeline.io import metric_keys as keys

    out = {keys.wrbm_reduction(reference_hz, g, source=s) for g in (1, 2) for s in (None, "exp", "tunnel")}
    for name in ("chirp_max_attenuation_db", "chirp_max_amplification_db", "gain_margin_db", "phase_margin_deg"):
        out |= {keys.per_airspeed(name, u) for u in airspeeds_ms}
    out |= {keys.per_actuator_set("max_amplification_db", s) for s in sets}
    out |= {keys.calm_air("flap_std_deg", "nonlinear", None if i == 0 else s) for i, s in enumerate(sets)}
    return out


def _good_run_for(reference_hz, airspeeds_ms, sets) -> dict:
    """:func:`good_run` with its keys built by metric_keys for another reference frequency and airspeeds."""
    from pipeline.io import metric_keys as keys

    m = {"one_minus_cos_attenuation_db.H0.5m": -6.0, "one_minus_cos_attenuation_db.H2.5m": -1.0,
         keys.wrbm_reduction(reference_hz, 1): 70.0, keys.wrbm_reduction(reference_hz, 2): 55.0,
         "rate_limit_wrbm_increase_pct": 40.0, "rate_limit_wrbm_p2p_after_nm": 70.0,
         "rate_limit_wrbm_p2p_open_nm": 167.0, "sequential_max_switch_overshoot_pct": 4.0,
         keys.per_airspeed("chirp_max_attenuation_db", airspeeds_ms[0]): 18.5}
    for u in airspeeds_ms:
        m.update({keys.per_airspeed("chirp_max_amplification_db", u): 3.0,
                  keys.per_airspeed("gain_margin_db", u): 8.0, keys.per_airspeed("phase_margin_deg", u): 50.0})
    for i, (s, amp) in enumerate(zip(sets, (6.0, 5.0, 2.0, 1.0))):
        m[keys.per_actuator_set("max_amplification_db", s)] = amp
        m[keys.calm_air("flap_std_deg", "nonlinear", None if i == 0 else s)] = 0.2
    return m


@pytest.mark.parametrize("reference_hz, airspeeds_ms", [(8.6, (30.0, 40.0, 50.0)), (7.9, (120.0, 137.5))])
def test_every_key_the_findings_read_is_one_metric_keys_builds(reference_hz, airspeeds_ms):
    """The demonstrator's 8.6 Hz and the Goland wing's 7.9 Hz: the findings read only keys that
    pipeline.io.metric_keys builds (as the stages write them), and with them every row agrees."""
    from pipeline.report.findings import sac_against_baseline

    sets = ("flap4", "flaps34", "flaps234", "flaps1234")
    verify = _Recording(_good_run_for(reference_hz, airspeeds_ms, sets))
    from pipeline.io import metric_keys as keys
    compare = _Recording({keys.wrbm_reduction(reference_hz, 1, source="exp"): 66.0,
                          keys.wrbm_reduction(reference_hz, 2, source="exp"): 52.0})
    where = dict(reference_hz=reference_hz, airspeeds_ms=airspeeds_ms, nominal_airspeed_ms=airspeeds_ms[0])
    rows = check_findings(verify, compare, sets=sets, **where)
    assert all(r.agrees is True for r in rows), [(r.key, r.this_run) for r in rows if not r.agrees]
    built = _built_keys(reference_hz, airspeeds_ms, sets)
    # found by iterating over the metrics, not built: the 1-cos block's gust lengths, a key's seed statistics
    nested = {k for k in verify.read if k.startswith(("one_minus_cos_attenuation_db.", "seeds."))}
    assert verify.read - nested <= built | PLAIN_NAMES, sorted(verify.read - nested - built - PLAIN_NAMES)
    assert compare.read <= built
    if reference_hz != 8.6:
        assert not any("8p6hz" in k for k in verify.read | compare.read)

    # the controllers' comparison reads the same grammar (tunnel_ keys and the nominal set's calm air)
    entry = _Recording({**_good_run_for(reference_hz, airspeeds_ms, ("flap4",)), "family": "sac",
                        "actuator_set": "flap4", keys.wrbm_reduction(reference_hz, 1, source="tunnel"): 66.0,
                        keys.wrbm_reduction(reference_hz, 2, source="tunnel"): 52.0})
    baseline = {**entry, "family": "static", "closed_loop_stable_all_airspeeds": True}
    name, sac, base = sac_against_baseline({"flap4": entry, "static_flap4": baseline}, "flap4", **where)
    assert name == "static_flap4"
    assert {r.key: r.agrees for r in sac}["P2"] is True and {r.key: r.agrees for r in base}["margins"] is True
    assert entry.read <= built | PLAIN_NAMES | {"family", "actuator_set", "closed_loop_stable_all_airspeeds"}
