"""CF attributes on the netCDF files the pipeline writes (pipeline/io/cf.py).

The check of every output of a whole tiny-profile run is in CI's pipeline job (`python -m pipeline.io.cf data`);
here the writers' shared part and each hand-written format.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from pipeline.io.atomic import write_netcdf
from pipeline.io.cf import CONVENTIONS, cf_problems, long_name_for, main


def test_write_netcdf_adds_conventions_and_long_names(tmp_path):
    ds = xr.Dataset({"acc_5a": ("time", np.zeros(3), {"units": "m/s^2"}),
                     "wrbm": ("time", np.ones(3), {"units": "N m", "description": "wing root bending moment"}),
                     "count": ("time", np.arange(3), {"long_name": "sample number"})},
                    coords={"time": ("time", np.arange(3) * 1e-3, {"units": "s"})})
    write_netcdf(ds, tmp_path / "x.nc")
    assert list(cf_problems(tmp_path / "x.nc")) == []
    with xr.open_dataset(tmp_path / "x.nc") as back:
        assert back.attrs["Conventions"] == CONVENTIONS and back.attrs["project"] == "gla-pipeline"
        assert back.acc_5a.attrs["long_name"] == "vertical acceleration at sensor 5a"
        assert back.wrbm.attrs["long_name"] == "wing root bending moment" and "description" not in back.wrbm.attrs
        assert back["count"].attrs["units"] == "1"


def test_the_check_names_what_a_file_lacks(tmp_path):
    xr.Dataset({"mystery": ("x", np.zeros(2))}).to_netcdf(tmp_path / "bad.nc")
    problems = list(cf_problems(tmp_path / "bad.nc"))
    assert any("Conventions" in p for p in problems)
    assert any(p.endswith("mystery: no long_name") for p in problems)
    assert any(p.endswith("mystery: no units") for p in problems)
    assert main([str(tmp_path)]) == 1


def test_vocabulary_of_signals():
    assert long_name_for("flap4_cmd") == "commanded deflection of flap 4"
    assert long_name_for("exp_Mx") == "measured wing root bending moment"
    assert long_name_for("sim_flap2") == "simulated measured deflection of flap 2"
    assert long_name_for("no_such_thing") is None


def test_units_that_are_not_udunits_are_problems_and_decibels_become_one(tmp_path):
    from pipeline.io.cf import DECIBEL_COMMENT, unit_problem

    assert unit_problem("degree") is None and unit_problem("degree/s") is None and unit_problem("1") is None
    assert unit_problem("N m") is None and unit_problem("m/s^2") is None
    for bad in ("deg", "deg/s", "rad per observation unit", "dB"):
        assert unit_problem(bad) is not None, bad
    xr.Dataset({"phase": ("f", np.zeros(2), {"units": "deg", "long_name": "phase"})},
               coords={"f": ("f", [1.0, 2.0], {"units": "Hz", "long_name": "frequency"})}).to_netcdf(
        tmp_path / "bad.nc")
    assert [p.split(": ", 1)[1] for p in cf_problems(tmp_path / "bad.nc") if "phase" in p] == [
        "units 'deg' are not UDUNITS-2 ([UT_UNKNOWN] Failed to parse unit \"deg\")"]
    ds = xr.Dataset({"attenuation": ("f", np.zeros(2), {"units": "dB", "long_name": "attenuation"})},
                    coords={"f": ("f", [1.0, 2.0], {"units": "Hz", "long_name": "frequency"})})
    write_netcdf(ds, tmp_path / "db.nc")
    assert list(cf_problems(tmp_path / "db.nc")) == []
    with xr.open_dataset(tmp_path / "db.nc") as back:
        assert back.attenuation.attrs["units"] == "1" and back.attenuation.attrs["comment"] == DECIBEL_COMMENT


def test_every_unit_the_writers_spell_is_udunits():
    """The unit strings in the writers' source (``_var``/``var`` calls and ``"units": ...`` attributes)."""
    import re

    from pipeline.config import REPO_ROOT
    from pipeline.io.cf import DECIBEL, unit_problem

    found = {}
    for path in (REPO_ROOT / "pipeline").rglob("*.py"):
        text = path.read_text()
        for match in re.finditer(r'"units":\s*"([^"]*)"|\b_?var\((?:[^()]|\([^()]*\))*?,\s*"([^"]*)"\s*,\s*(?:f?"|\w)',
                                 text):
            found.setdefault(match.group(1) if match.group(1) is not None else match.group(2), set()).add(path.name)
    assert {"degree", "N m", "1"} <= set(found)
    bad = {u: sorted(files) for u, files in found.items() if u != DECIBEL and unit_problem(u)}
    assert not bad, bad
