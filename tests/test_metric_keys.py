"""The metric-key builder: one spelling per quantity, today's names for the demonstrator, templates for the report."""

import re
from pathlib import Path

import pytest

from pipeline.io import metric_keys as keys
from pipeline.io.errors import ConfigError
from pipeline.io.metric_keys import KeyContext
from pipeline.model.responses import reference_frequency, with_frequency
from pipeline.model.toy import toy_ase_model

DOC = Path(__file__).resolve().parents[1] / "docs" / "metric-keys.md"


def test_tags():
    assert keys.frequency_tag(8.6) == "8p6hz"
    assert keys.frequency_tag(12.0) == "12hz"
    assert keys.frequency_tag(10.25) == "10p25hz"
    assert keys.airspeed_tag(30.0) == "30ms"
    assert keys.airspeed_tag(32.5) == "32p5ms"
    assert keys.per_airspeed("gain_margin_db", 50) == "gain_margin_db_50ms"
    with pytest.raises(ValueError):
        keys.frequency_tag(float("nan"))


def test_the_keys_people_script_against_keep_their_names():
    """metrics/verify.json, compare.json, controllers.json and train_<set>.json of the default run."""
    f = 8.6
    assert keys.wrbm_reduction(f, 1) == "wrbm_reduction_pct_8p6hz_1gen"
    assert keys.wrbm_reduction(f, 2) == "wrbm_reduction_pct_8p6hz_2gen"
    assert keys.wrbm_reduction(f, 1, linear_plant=True) == "wrbm_reduction_pct_8p6hz_1gen_linear_plant"
    assert keys.wrbm_reduction(f, 1, source="exp") == "exp_wrbm_reduction_pct_8p6hz_1gen"
    assert keys.wrbm_reduction(f, 2, source="tunnel") == "tunnel_wrbm_reduction_pct_8p6hz_2gen"
    assert keys.wrbm_reduction(f) == "wrbm_reduction_pct_8p6hz"
    assert keys.wrbm_p2p("open", f, 1) == "wrbm_p2p_open_nm_8p6hz_1gen"
    assert keys.wrbm_p2p("closed", f, 2) == "wrbm_p2p_closed_nm_8p6hz_2gen"
    assert keys.flap_wrbm_authority(f) == "flap_wrbm_authority_8p6hz"
    assert keys.per_actuator_set("max_amplification_db", "flaps34") == "set_flaps34_max_amplification_db"
    assert keys.calm_air("flap_std_deg", "nonlinear") == "calm_air_flap_std_deg_nonlinear"
    assert keys.calm_air("flap_mean_deg", "linear", "flaps234") == "calm_air_flap_mean_deg_linear_flaps234"
    with pytest.raises(ValueError):
        keys.calm_air("flap_std_deg", "measured")
    with pytest.raises(ValueError):
        keys.per_actuator_set("max_amplification_db", "flaps.34")
    with pytest.raises(ValueError):
        keys.wrbm_p2p("shut", f)
    with pytest.raises(ValueError):
        keys.wrbm_reduction(f, 3)


def test_the_families_once_spelled_inline_keep_their_spellings():
    """Keys that stages built with f-strings before issue 22 (verify, controllers, the gates, the report): the
    builders give the very strings the committed metrics hold."""
    for h in (0.5, 1.0, 1.5, 2.0, 2.5, 0.25, 10.0):
        assert keys.gradient_label(h) == f"H{h:g}m"                # "H0.5m", "H1m": the "." stays
        assert keys.gradient_of_label(keys.gradient_label(h)) == h
        assert keys.per_gradient("one_minus_cos_attenuation_db", h) == f"one_minus_cos_attenuation_db_H{h:g}m"
    assert keys.gradient_label(0.5) == "H0.5m" and keys.gradient_tag(0.5) == "H0p5m"
    assert sorted(["H2.5m", "H1m", "H0.5m", "H10m"], key=keys.gradient_of_label) == ["H0.5m", "H1m", "H2.5m", "H10m"]
    with pytest.raises(ValueError):
        keys.gradient_of_label("0.5m")
    assert keys.generators_tag(1) == "1gen"
    assert keys.per_generators("harmonic_flap_saturated_fraction", 2) == "harmonic_flap_saturated_fraction_2gen"
    with pytest.raises(ValueError):
        keys.per_generators("harmonic_flap_saturated_fraction", 3)
    assert keys.envelope_min("disk_phase_margin_deg") == "disk_phase_margin_deg_min_envelope"
    assert keys.sequential_segment(0, "off") == "sequential_wrbm_p2p_nm_0_off"
    assert keys.sequential_segment(2, "flaps34", linear_plant=True) == "sequential_wrbm_p2p_nm_2_flaps34_linear_plant"
    assert keys.calm_air("flap_offset_deg", "linear") == "calm_air_flap_offset_deg_linear"


def test_every_builder_output_matches_the_grammar_and_the_old_spellings_do_not():
    built = [keys.wrbm_p2p(loop, f, g, source=s, linear_plant=lin) for loop in keys.LOOPS for f in (8.6, 12.0)
             for g in (None, 1, 2) for s in keys.SOURCES for lin in (False, True)]
    built += [keys.wrbm_reduction(f, g, source=s, linear_plant=lin) for f in (7.9, 15.0) for g in (None, 1, 2)
              for s in keys.SOURCES for lin in (False, True)]
    assert all(keys.WRBM_KEY.match(k) for k in built)
    for renamed in keys.RENAMED.values():
        for old, new in renamed.items():
            assert not keys.WRBM_KEY.match(old), old
            assert keys.WRBM_KEY.match(new), new


def test_the_renaming_table_in_docs_is_the_one_in_the_code():
    section = DOC.read_text().split("## issue 12: one metric-key builder", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| (.+?) \| `([a-z0-9_]+)` \| `([a-z0-9_]+)` \|$", section, flags=re.M)
    documented = {}
    for file, old, new in rows:
        documented.setdefault(file, {})[old] = new
    assert documented == keys.RENAMED


def test_templates_expand_for_the_run_and_name_the_key_of_a_bad_one():
    ctx = KeyContext(reference_hz=7.9, airspeeds_ms=(100.0, 120.0), design_airspeed_ms=120.0)
    assert keys.expand("verify.json:wrbm_reduction_pct_{ref}_1gen", ctx) == "verify.json:wrbm_reduction_pct_7p9hz_1gen"
    assert keys.expand("at {ref_hz} Hz, {U_design_ms} m/s", ctx) == "at 7.9 Hz, 120 m/s"
    assert keys.expand("chirp_max_amplification_db_{U_max}", ctx) == "chirp_max_amplification_db_120ms"
    assert keys.expand_per_airspeed(["gain_margin_db_{U}", "kind"], ctx) == [
        "gain_margin_db_100ms", "gain_margin_db_120ms", "kind"]
    with pytest.raises(ConfigError, match=r"report.headline\[3\].*\{reference\}|reference"):
        keys.expand("wrbm_{reference}", ctx, "report.headline[3]")


def test_reference_frequency_is_the_rounded_first_bending_of_the_model():
    model = toy_ase_model(freqs_hz=(11.32, 40.0))
    assert reference_frequency(model) == pytest.approx(11.3)
    assert reference_frequency(model, resolution_hz=0.5) == pytest.approx(11.5)
    assert reference_frequency(model, configured_hz=9.0) == 9.0
    assert keys.frequency_tag(reference_frequency(model)) == "11p3hz"      # no floating-point noise in the tag
    assert keys.frequency_tag(reference_frequency(toy_ase_model())) == "8p6hz"


def test_sweeps_always_contain_the_reference_frequency():
    assert with_frequency([7.0, 8.6, 10.0], 8.6) == [7.0, 8.6, 10.0]
    assert with_frequency([10.0, 7.0], 8.3) == [7.0, 8.3, 10.0]
