"""The rig-data format: a file written with plain netCDF4 identifies; bad rig data fails clearly, writes nothing."""

import math

import netCDF4
import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.actuators import identify
from pipeline.actuators.identification import identify_flap
from pipeline.actuators.rig import simulate_campaign
from pipeline.actuators.rig_format import read_rig_record
from pipeline.config import compose_config
from pipeline.io.errors import InputError

TESTS = ("frf", "static", "step", "cyclic")


@pytest.fixture(scope="module")
def flap4_record():
    cfg = compose_config()
    return simulate_campaign(cfg.actuators, cfg.rig, list(cfg.actuators.flaps))[3]


def write_with_plain_netcdf4(record, path, skip_test=None, edit=None):
    """A rig file as a user would write it: netCDF4 only, degrees, source=measured, no truth attributes.

    ``edit(test_name, arrays)`` may modify the arrays (dict of numpy arrays in deg / s) before writing;
    it may also return replacement ``units`` per variable.
    """
    with netCDF4.Dataset(path, "w") as nc:
        nc.format_version = "1"
        nc.flap = "flap4"
        nc.source = "measured"
        nc.sample_rate_hz = 10000.0
        for name in TESTS:
            if name == skip_test:
                continue
            test = record.tests[name]
            arrays = {"time": test.time.copy(), "command": np.degrees(test.command),
                      "laser": np.degrees(test.laser), "hall": np.degrees(test.hall)}
            units = {"time": "s", "command": "deg", "laser": "deg", "hall": "deg"}
            if edit is not None:
                units.update(edit(name, arrays) or {})
            group = nc.createGroup(name)
            group.createDimension("time", arrays["time"].size)
            for key, values in arrays.items():
                variable = group.createVariable(key, "f8", ("time",))
                variable.units = units[key]
                variable[:] = values
            if name == "frf":
                group.createDimension("dwell", test.dwells["frequency_hz"].size)
                for key, source_key, unit in (("dwell_frequency", "frequency_hz", "Hz"),
                                              ("dwell_start", "start_s", "s"), ("dwell_stop", "stop_s", "s")):
                    variable = group.createVariable(key, "f8", ("dwell",))
                    variable.units = unit
                    variable[:] = test.dwells[source_key]
            if name == "cyclic":
                group.analysis_start_s = float(test.attrs["analysis_start_s"])


def test_a_plain_netcdf4_file_in_degrees_loads_and_identifies(flap4_record, tmp_path):
    path = tmp_path / "flap4.nc"
    write_with_plain_netcdf4(flap4_record, path)
    record = read_rig_record(path)
    assert record.source == "measured" and record.truth is None
    np.testing.assert_allclose(record.tests["step"].laser, flap4_record.tests["step"].laser, rtol=1e-12)
    identified = identify_flap(record, compose_config().identify).params
    truth = flap4_record.truth
    assert identified["time_constant_s"] == pytest.approx(truth["time_constant_s"], rel=0.05)
    assert identified["dead_time_s"] == pytest.approx(truth["dead_time_s"], abs=1e-3)
    assert identified["backlash_rad"] == pytest.approx(truth["backlash_rad"], abs=math.radians(0.2))


def _nan_in_static_laser(name, arrays):
    if name == "static":
        arrays["laser"][1234] = np.nan


def _jitter_in_frf_time(name, arrays):
    if name == "frf":
        arrays["time"][5000:] += 0.3e-4


def _wrong_units_of_step_command(name, arrays):
    if name == "step":
        return {"command": "m"}


def _drift_after_steps(name, arrays):
    if name == "step":
        arrays["laser"] += 5.0 * arrays["time"]  # 5 deg/s creep: the flap never settles


BAD_DATA = [
    ("missing test", dict(skip_test="cyclic"), "test cyclic"),
    ("NaN samples", dict(edit=_nan_in_static_laser), r"static/laser.*NaN"),
    ("non-uniform time base", dict(edit=_jitter_in_frf_time), r"frf/time.*uniform time base"),
    ("wrong units", dict(edit=_wrong_units_of_step_command), r"step/command units.*'rad' or 'deg'.*'m'"),
    ("step never settles", dict(edit=_drift_after_steps), r"test step.*settles"),
]


@pytest.mark.parametrize("case, writer_options, message", BAD_DATA, ids=[case for case, *_ in BAD_DATA])
def test_bad_rig_data_names_file_test_and_problem_and_writes_nothing(flap4_record, tmp_path, case,
                                                                     writer_options, message):
    rig_dir = tmp_path / "rig"
    rig_dir.mkdir()
    write_with_plain_netcdf4(flap4_record, rig_dir / "flap4.nc", **writer_options)
    cfg = OmegaConf.merge(compose_config(), {
        "actuators": {"flaps": ["flap4"]},
        "paths": {"rig": str(rig_dir), "actuators": str(tmp_path / "act"), "metrics": str(tmp_path / "metrics"),
                  "plots": str(tmp_path / "plots")}})
    with pytest.raises(InputError, match=message) as error:
        identify.run(cfg)
    assert "flap4.nc" in str(error.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig"]  # no output folder, no file
