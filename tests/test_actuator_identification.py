"""Identification accuracy on the synthetic ground-test campaign (issue 3 acceptance bounds)."""

import json
import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.actuators import identify, rig
from pipeline.sim.actuators import ActuatorParams
from pipeline.sim.identified_file import read_identified_params
from pipeline.actuators.identification import fit_static, identify_flap
from pipeline.actuators.identify_outputs import METRIC_PARAMETERS
from pipeline.actuators.rig import simulate_campaign
from pipeline.config import compose_config

# issue 3: tau 5 %, dead time 1 ms, rate limit 5 %, position limit 0.5 deg, backlash 0.2 deg, scaling 1 %
BOUNDS = {"time_constant_s": ("rel", 0.05), "dead_time_s": ("abs", 1e-3), "rate_limit_rads": ("rel", 0.05),
          "position_limit_rad": ("abs", math.radians(0.5)), "backlash_rad": ("abs", math.radians(0.2)),
          "scaling": ("rel", 0.01)}


def identification_errors(noise_factor):
    cfg = compose_config()
    cfg.rig.sensors.noise_factor = noise_factor
    records = simulate_campaign(cfg.actuators, cfg.rig, list(cfg.actuators.flaps))
    out = {}
    for record in records:
        params = identify_flap(record, cfg.identify).params
        out[record.flap] = {key: (params[key], record.truth[key]) for key in BOUNDS}
    return out


@pytest.mark.parametrize("noise_factor", [1.0, 2.0], ids=["default noise", "doubled noise"])
def test_every_flap_is_identified_within_the_bounds(noise_factor):
    for flap, values in identification_errors(noise_factor).items():
        for key, (identified, true) in values.items():
            kind, bound = BOUNDS[key]
            error = abs(identified - true) / (true if kind == "rel" else 1.0)
            assert error <= bound, f"{flap} {key}: identified {identified:.6g}, true {true:.6g}"


def test_truth_differs_between_flaps_so_the_test_is_not_trivial():
    cfg = compose_config()
    records = simulate_campaign(cfg.actuators, cfg.rig, list(cfg.actuators.flaps))
    taus = [r.truth["time_constant_s"] for r in records]
    nominal = ActuatorParams.from_config(cfg.actuators)
    assert np.ptp(taus) > 0.02 * np.mean(taus)
    assert not np.allclose(taus, nominal.time_constant_s)


def test_static_fit_recovers_scaling_backlash_and_plateaus_from_exact_levels():
    scaling, half, limit = 1.02, math.radians(0.5), math.radians(16.0)
    command = np.radians(np.array([0, 4, 8, 12, 16, 20, 16, 12, 8, 4, 0, -4, -8, -12, -16, -20, -16, -12, -8, -4,
                                   0.0]))
    direction = np.sign(np.diff(command, prepend=command[0]))
    servo = np.clip(scaling * command, -limit, limit)
    flap = np.zeros_like(servo)  # exact play operator on the settled servo positions
    for i in range(1, servo.size):
        flap[i] = np.clip(flap[i - 1], servo[i] - half, servo[i] + half)
    levels = {"command": command, "deflection": flap, "hall": flap, "direction": direction}
    fit = fit_static(levels, math.radians(0.1), "exact levels")
    assert fit.scaling == pytest.approx(scaling, rel=1e-9)
    assert fit.backlash_rad == pytest.approx(2 * half, rel=1e-6)
    assert fit.position_limit_rad == pytest.approx(limit, rel=1e-9)


def test_rig_and_identify_stages_write_their_outputs(tmp_path):
    cfg = compose_config()
    cfg = OmegaConf.merge(cfg, {"paths": {"rig": str(tmp_path / "rig"), "actuators": str(tmp_path / "act"),
                                          "metrics": str(tmp_path / "metrics"), "plots": str(tmp_path / "plots")}})
    written = rig.run(cfg)
    assert [p.name for p in written] == [f"{flap}.nc" for flap in cfg.actuators.flaps]
    identify.run(cfg)
    params = read_identified_params(tmp_path / "act" / "identified.json", flaps=["flap4"])
    assert params.flaps == ("flap4",)
    metrics = json.loads((tmp_path / "metrics" / "summaries" / "actuators.json").read_text())
    assert metrics["source"] == "synthetic"
    for flap, entry in metrics["flaps"].items():
        for label, *_ in METRIC_PARAMETERS:
            assert entry[label]["within_bound"], (flap, label, entry[label])
    assert sorted(p.name for p in (tmp_path / "plots" / "identify").iterdir()) == \
        sorted(f"{flap}.{ext}" for flap in cfg.actuators.flaps for ext in ("png", "svg"))   # PNG and SVG
    import xarray as xr

    frf = xr.open_dataset(tmp_path / "act" / "fits.nc", group="flap4/frf")
    assert frf.frequency.size == len(cfg.rig.frf.frequencies_hz)
    np.testing.assert_allclose(frf.fitted_gain, frf.measured_gain, rtol=0.02)
    frf.close()


def test_a_zero_truth_has_no_relative_error_and_its_bound_is_checked():
    """A rig without backlash (true b = 0): the metrics give its error and bound check and no relative error
    (the relative error of a zero truth was a division by zero); a relative bound of a zero truth passes only
    an exact value. The model curves need no element by name: the static fit's zero is added to the chain's."""
    from types import SimpleNamespace

    from pipeline.actuators.identify_outputs import accuracy_metrics, fit_datasets

    cfg = compose_config(["actuators.backlash_deg=0", "rig.truth_spread.backlash_deg=0"])
    record = simulate_campaign(cfg.actuators, cfg.rig, ["flap1"])[0]
    assert record.truth["backlash_rad"] == 0.0
    result = identify_flap(record, cfg.identify)
    entry = accuracy_metrics(result, record.truth, cfg.identify.acceptance)["backlash_deg"]
    assert entry["true"] == 0.0 and entry["relative_error"] is None and entry["bound_kind"] == "abs"
    assert entry["within_bound"] and entry["identified_minus_true"] == entry["identified"]
    cyclic = fit_datasets(record, result, "laser")["cyclic"]
    assert float(np.sqrt(np.mean((cyclic.fitted - cyclic.measured) ** 2))) < math.radians(0.1)

    params = {key: 0.01 for _, key, _, _ in METRIC_PARAMETERS}
    fake = SimpleNamespace(params=params, diagnostics={"frf_delay_s": 0.0, "hall_gain": 1.0})
    for identified, passes in ((0.0, True), (1e-9, False)):
        truth = dict(params, scaling=0.0)
        fake.params = dict(params, scaling=identified)
        scaling = accuracy_metrics(fake, truth, cfg.identify.acceptance)["scaling"]
        assert scaling["bound_kind"] == "rel" and scaling["relative_error"] is None
        assert scaling["within_bound"] is passes
