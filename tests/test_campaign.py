"""The campaign file format: round trip, a hand-written netCDF4 file, and per-run validation."""

import numpy as np
import pytest

from pipeline.io.errors import InputError
from pipeline.windtunnel.campaign import (SIGNAL_UNITS, CampaignRun, RunMeta, read_campaign, write_campaign)

FS = 500.0


def _run(run_id="run_001", frequency=8.6, controller="none", repeat=1, n=1000, amplitude=80.0):
    t = np.arange(n) / FS
    signals = {name: np.zeros(n) for name in SIGNAL_UNITS}
    signals["Mx"] = amplitude * np.sin(2 * np.pi * frequency * t)
    signals["flap4"] = np.deg2rad(2.0) * np.cos(2 * np.pi * frequency * t)
    meta = RunMeta(generators=1, frequency_hz=frequency, airspeed_ms=30.0, controller=controller,
                   repeat=repeat, sample_rate_hz=FS, source="synthetic")
    return CampaignRun(run_id=run_id, meta=meta, time=t, signals=signals)


def test_round_trip_keeps_settings_and_signals(tmp_path):
    path = tmp_path / "campaign.nc"
    runs = [_run("a"), _run("b", frequency=10.0, controller="flap4", repeat=2)]
    write_campaign(path, runs, {"source": "synthetic", "perturbations": {"stiffness_scale": 1.02}})
    campaign = read_campaign(path)
    assert [r.run_id for r in campaign.runs] == ["a", "b"]
    assert campaign.rejected == []
    assert campaign.attrs["source"] == "synthetic"
    b = campaign.runs[1]
    assert b.meta == runs[1].meta
    assert b.meta.gla_active and not campaign.runs[0].meta.gla_active
    # stored with 5 significant digits (quantised for compression)
    np.testing.assert_allclose(b.signals["Mx"], runs[1].signals["Mx"], rtol=1e-4, atol=1e-9)
    assert campaign.select(controller="flap4") == [b]


def _write_by_hand(path, runs, format_version="1.0"):
    """A campaign written with the plain netCDF4 library, as a user's DAQ export script would."""
    import netCDF4

    with netCDF4.Dataset(path, "w") as nc:
        if format_version is not None:
            nc.format_version = format_version
        nc.source = "measured"
        nc.campaign = "hand-written test"
        for run in runs:
            g = nc.createGroup(run["id"])
            g.createDimension("time", len(run["time"]))
            v = g.createVariable("time", "f8", ("time",))
            v[:] = run["time"]
            v.units = "s"
            for name, (values, unit) in run["signals"].items():
                v = g.createVariable(name, "f8", ("time",))
                v[:] = values
                v.units = unit
            for key, value in run["attrs"].items():
                g.setncattr(key, value)


def _hand_run(run_id, drop_var=None, drop_attr=None, units_override=None, repeat=None):
    n, f = 1500, 8.6
    t = np.arange(n) / FS
    signals = {name: (np.zeros(n), unit) for name, unit in SIGNAL_UNITS.items()}
    signals["Mx"] = (80 * np.sin(2 * np.pi * f * t), "N m")
    signals["flap4"] = (3.0 * np.sin(2 * np.pi * f * t), "deg")  # DAQ in degrees: converted on reading
    if units_override:
        name, unit = units_override
        signals[name] = (signals[name][0], unit)
    if drop_var:
        del signals[drop_var]
    # repeats of one test point need distinct repeat indices: by default each run id gets its own
    repeat = repeat if repeat is not None else 1 + sum(ord(c) for c in run_id) % 1000
    attrs = {"generators": 1, "frequency_hz": f, "airspeed_ms": 30.0, "controller": "none", "repeat": repeat,
             "sample_rate_hz": FS, "source": "measured"}
    if drop_attr:
        del attrs[drop_attr]
    return {"id": run_id, "time": t, "signals": signals, "attrs": attrs}


def test_file_written_with_plain_netcdf4_loads(tmp_path):
    path = tmp_path / "by_hand.nc"
    _write_by_hand(path, [_hand_run("r1"), _hand_run("r2")])
    campaign = read_campaign(path, strict=True)
    assert len(campaign.runs) == 2
    run = campaign.runs[0]
    assert run.meta.frequency_hz == pytest.approx(8.6) and run.meta.source == "measured"
    assert np.max(run.signals["flap4"]) == pytest.approx(np.deg2rad(3.0), rel=1e-3)


@pytest.mark.parametrize("bad, field", [
    (dict(drop_var="acc_5a"), "acc_5a"),
    (dict(drop_attr="frequency_hz"), "frequency_hz"),
    (dict(units_override=("Mx", "kN")), "Mx.units"),
    (dict(units_override=("flap4", "m/s^2")), "flap4.units"),
])
def test_bad_run_error_names_run_and_field(tmp_path, bad, field):
    path = tmp_path / "bad.nc"
    _write_by_hand(path, [_hand_run("good"), _hand_run("broken", **bad)])
    with pytest.raises(InputError) as err:
        read_campaign(path, strict=True)
    assert err.value.field == field
    assert "broken" in err.value.source


def test_bad_run_among_good_ones_is_reported_and_skipped(tmp_path):
    path = tmp_path / "mixed.nc"
    _write_by_hand(path, [_hand_run("good1"), _hand_run("broken", drop_attr="frequency_hz"), _hand_run("good2")])
    campaign = read_campaign(path)
    assert [r.run_id for r in campaign.runs] == ["good1", "good2"]
    assert len(campaign.rejected) == 1 and "broken" in campaign.rejected[0].source


def test_campaign_without_a_valid_run_is_an_error(tmp_path):
    path = tmp_path / "all_bad.nc"
    _write_by_hand(path, [_hand_run("broken", drop_var="Mx")])
    with pytest.raises(InputError, match="broken"):
        read_campaign(path)


def test_non_finite_samples_reject_the_run(tmp_path):
    path = tmp_path / "nan.nc"
    run = _hand_run("dropout")
    run["signals"]["Mx"][0][100] = np.nan
    _write_by_hand(path, [_hand_run("good"), run])
    campaign = read_campaign(path)
    assert [r.run_id for r in campaign.runs] == ["good"]
    assert campaign.rejected[0].field == "Mx"


def test_a_clipped_sensor_channel_rejects_the_run_and_a_flap_at_its_stop_does_not(tmp_path):
    """A root moment piled at the edge of its range (saturated balance or DAQ) rejects the run, naming the channel
    and the level; the same flat top on a flap (resting on its stop) is physics and is read."""
    path = tmp_path / "clipped.nc"
    clipped = _run("clipped", repeat=2)
    clipped.signals["Mx"] = np.clip(clipped.signals["Mx"], -50.0, 50.0)
    at_stop = _run("at_stop", repeat=3)
    at_stop.signals["flap4"] = np.clip(at_stop.signals["flap4"], -np.deg2rad(1.0), np.deg2rad(1.0))
    write_campaign(path, [_run("good"), clipped, at_stop], attrs={"source": "synthetic"})
    campaign = read_campaign(path)
    assert [r.run_id for r in campaign.runs] == ["good", "at_stop"]
    (error,) = campaign.rejected
    assert "clipped" in error.source and error.field == "Mx" and "50 N m" in str(error)
    with pytest.raises(InputError, match="Mx"):
        read_campaign(path, strict=True)


def test_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError):
        read_campaign(tmp_path / "nope.nc")
