"""Fuzz suite of bad inputs (issue 14): raw matrices, rig files, campaign files and config values.

Every case runs the stage (or reader) a user would run on it, with its output folders already holding a previous
generation, and asserts that (1) the error names the file or config key and the field, and (2) no output was
written or changed. Cases are small edits of good files, so each one tests exactly one check.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import netCDF4
import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.io import loadmat, savemat

from pipeline.config import compose_config
from pipeline.io.errors import ConfigError, InputError

TINY = ["+profile=ci"]


# ---- helpers: a previous generation of outputs, and the check that it survived --------------------------------
def _previous_generation(root: Path, names: list[str]) -> dict[str, str]:
    """Files with known bytes at every output path; returns {relative path: sha256}."""
    out = {}
    for name in names:
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(f"previous generation of {name}\n".encode())
        out[name] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def _assert_untouched(root: Path, previous: dict[str, str], inputs: set[str]) -> None:
    now = {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
           for p in root.rglob("*") if p.is_file() and p.relative_to(root).as_posix() not in inputs}
    assert now == previous, "a rejected input wrote or changed an output"


# ==== raw matrices -> assemble ===================================================================================
@pytest.fixture(scope="module")
def good_raw(tmp_path_factory) -> Path:
    from pipeline.io.raw_matrices import save_raw_matrices
    from pipeline.model.raw_matrices import raw_matrices
    from pipeline.model.wing import wing_from_config

    cfg = compose_config(TINY)
    path = tmp_path_factory.mktemp("raw") / "good.mat"
    save_raw_matrices(raw_matrices(wing_from_config(cfg.wing), float(cfg.flow.mach)), path, {"wing": "tiny"})
    return path


def _mat(path: Path) -> dict:
    return {k: v for k, v in loadmat(path).items() if not k.startswith("__")}


def _edit(name, fn):
    def change(d):
        d[name] = fn(np.array(d[name]))
    return change


def _drop(name):
    return lambda d: d.pop(name)


def _set(name, value):
    def change(d):
        d[name] = value
    return change


def _entry(a, index, value):
    a = a.astype(complex if np.iscomplexobj(a) or np.iscomplexobj(value) else float)
    a[index] = value
    return a


def _asymmetric(a):
    a = a.astype(float).copy()
    a[0, 1] += 0.1 * np.abs(a).max()
    return a


def _scaled_diagonal(i, factor):
    def fn(a):
        a = a.astype(float).copy()
        a[i, i] *= factor
        return a
    return fn


RAW_CASES = [
    # (id, change, field, words in the message)
    ("no format_version", _drop("format_version"), "format_version", "missing"),
    ("format_version 9.9", _set("format_version", "9.9"), "format_version", "'9.9'"),
    ("foreign format_name", _set("format_name", "nastran-op4"), "format_name", "gla-raw-matrices"),
    ("complex kred", _edit("kred", lambda a: a.astype(complex) + 1e-3j), "kred", "complex"),
    ("complex Kff", _edit("Kff", lambda a: a.astype(complex) * (1 + 0.01j)), "Kff", "complex"),
    ("text Kff", _set("Kff", "diag(omega^2)"), "Kff", "text"),
    ("text kred", _set("kred", "0 0.1 0.2"), "kred", "text"),
    ("cell Mff", _set("Mff", np.array([[1.0], "x"], dtype=object)), "Mff", "cell array"),
    ("transposed PHIgf", _edit("PHIgf", lambda a: a.T.copy()), "PHIgf", "transposed?"),
    ("PHIgf a mode short", _edit("PHIgf", lambda a: a[:, :-1]), "PHIgf", "shape"),
    ("missing Qjj", _drop("Qjj"), "Qjj", "missing"),
    ("missing Bff", _drop("Bff"), "Bff", "missing"),
    ("non-square Mff", _edit("Mff", lambda a: a[:, :-1]), "Mff", "square"),
    ("Mgg not 6 DOFs per node", _edit("Mgg", lambda a: a[:-6, :-6]), "Mgg", "6 DOFs per node"),
    ("grid_g with 2 coordinates", _edit("grid_g", lambda a: a[:, :2]), "grid_g", "shape"),
    ("three flaps in D1jc", _edit("D1jc", lambda a: a[:, :3]), "D1jc", "flaps"),
    ("nine sensors in Tsg", _edit("Tsg", lambda a: a[:9]), "Tsg", "accelerometers"),
    ("xj as a matrix", _edit("xj", lambda a: np.tile(a.reshape(-1, 1), (1, 2))), "xj", "1-D array"),
    ("NaN in PHIgf", _edit("PHIgf", lambda a: _entry(a, (7, 1), np.nan)), "PHIgf", "NaN or Inf"),
    ("Inf in Qjj", _edit("Qjj", lambda a: _entry(a, (1, 2, 3), np.inf)), "Qjj", "NaN or Inf"),
    ("negative Bff", _edit("Bff", lambda a: -a), "Bff", "non-negative damping"),
    ("asymmetric Kff", _edit("Kff", _asymmetric), "Kff", "symmetric"),
    ("indefinite Kff", _edit("Kff", _scaled_diagonal(0, -1.0)), "Kff", "semi-definite"),
    ("singular Mff", _edit("Mff", _scaled_diagonal(2, 0.0)), "Mff", "positive definite"),
    ("indefinite Mgg", _edit("Mgg", lambda a: a - 2 * np.abs(a).max() * np.eye(len(a))), "Mgg", "semi-definite"),
    ("asymmetric Kgg", _edit("Kgg", _asymmetric), "Kgg", "symmetric"),
    ("kred not from 0", _edit("kred", lambda a: a.ravel() + 0.01), "kred", "starting at 0"),
    ("kred decreasing", _edit("kred", lambda a: a.ravel()[::-1].copy()), "kred", "increasing"),
    ("negative cref", _set("cref", -0.35), "cref", "positive"),
    ("supersonic mach", _set("mach", 1.4), "mach", "subsonic"),
    ("panel_flap index 7", _edit("panel_flap", lambda a: _entry(a.ravel(), 0, 7)), "panel_flap", "flap index"),
]


@pytest.mark.parametrize("label, change, field, words", RAW_CASES, ids=[c[0] for c in RAW_CASES])
def test_bad_raw_matrices_name_file_and_matrix_and_change_no_output(good_raw, tmp_path, label, change, field,
                                                                    words):
    from pipeline.model import assemble

    data = _mat(good_raw)
    change(data)
    bad = tmp_path / "mywing.mat"
    savemat(bad, data)
    previous = _previous_generation(tmp_path, ["models/ase_30ms.nc", "models/stability.nc", "metrics/model.json",
                                               "plots/model/vg_vf.png"])
    cfg = compose_config(TINY + ["model.source=file", f"paths.raw_matrices={bad}", f"paths.models={tmp_path}/models",
                                 f"paths.metrics={tmp_path}/metrics", f"paths.plots={tmp_path}/plots"])
    with pytest.raises(InputError) as error:
        assemble.run(cfg)
    message = str(error.value)
    assert message.startswith(str(bad)) and f"field '{field}'" in message and words in message, message
    _assert_untouched(tmp_path, previous, {"mywing.mat"})


@pytest.mark.parametrize("content, words", [(b"", "unreadable"), (b"MATLAB 5.0 but not really" * 10, "unreadable"),
                                            (None, "no such file")], ids=["empty", "garbage", "missing"])
def test_a_file_that_is_no_mat_file_is_named(tmp_path, content, words):
    from pipeline.model import assemble

    bad = tmp_path / "mywing.mat"
    if content is not None:
        bad.write_bytes(content)
    previous = _previous_generation(tmp_path, ["models/ase_30ms.nc", "metrics/model.json"])
    cfg = compose_config(TINY + ["model.source=file", f"paths.raw_matrices={bad}", f"paths.models={tmp_path}/models",
                                 f"paths.metrics={tmp_path}/metrics", f"paths.plots={tmp_path}/plots"])
    with pytest.raises(InputError, match=words) as error:
        assemble.run(cfg)
    assert str(bad) in str(error.value)
    _assert_untouched(tmp_path, previous, {"mywing.mat"} if content is not None else set())


# ==== rig files -> identify ======================================================================================
@pytest.fixture(scope="module")
def good_rig(tmp_path_factory) -> Path:
    from pipeline.actuators.rig import simulate_campaign
    from pipeline.actuators.rig_format import write_rig_record

    cfg = compose_config()
    record = simulate_campaign(cfg.actuators, cfg.rig, list(cfg.actuators.flaps))[3]
    path = tmp_path_factory.mktemp("rig") / "flap4.nc"
    write_rig_record(record, path)
    return path


def _root_attr(name, value):
    def change(nc):
        if value is None:
            nc.delncattr(name)
        else:
            nc.setncattr(name, value)
    return change


def _group_attr(group, name, value):
    def change(nc):
        nc.groups[group].setncattr(name, value)
    return change


def _samples(group, variable, fn):
    def change(nc):
        var = nc.groups[group].variables[variable]
        var[:] = fn(np.array(var[:]))
    return change


def _units(group, variable, units):
    def change(nc):
        nc.groups[group].variables[variable].units = units
    return change


RIG_CASES = [
    # (id, change, file name, field, words)
    ("no format_version", _root_attr("format_version", None), "flap4.nc", "format_version", "missing"),
    ("format_version 9.9", _root_attr("format_version", "9.9"), "flap4.nc", "format_version", "'9.9'"),
    ("foreign format_name", _root_attr("format_name", "dSPACE"), "flap4.nc", "format_name", "gla-actuator-rig"),
    ("sample rate as text", _root_attr("sample_rate_hz", "10000"), "flap4.nc", "attribute sample_rate_hz",
     "numeric"),
    ("negative sample rate", _root_attr("sample_rate_hz", -1.0), "flap4.nc", "attribute sample_rate_hz", "positive"),
    ("unknown source", _root_attr("source", "simulated"), "flap4.nc", "attribute source", "measured"),
    ("mislabelled flap", _root_attr("flap", "flap4"), "flap2.nc", "attribute flap", "'flap2'"),
    ("analysis start as text", _group_attr("cyclic", "analysis_start_s", "2.0"), "flap4.nc",
     "cyclic/attribute analysis_start_s", "inside the test"),
    ("analysis start after the end", _group_attr("cyclic", "analysis_start_s", 1.0e4), "flap4.nc",
     "cyclic/attribute analysis_start_s", "inside the test"),
    ("NaN in step/laser", _samples("step", "laser", lambda a: _entry(a, 100, np.nan)), "flap4.nc", "step/laser",
     "NaN"),
    ("metres for static/command", _units("static", "command", "m"), "flap4.nc", "static/command units",
     "'rad' or 'deg'"),
    ("jitter in frf/time", _samples("frf", "time", lambda a: a + (np.arange(a.size) > 5000) * 3e-5), "flap4.nc",
     "frf/time", "uniform time base"),
    ("time in ms", _units("frf", "time", "ms"), "flap4.nc", "frf/time units", "'s'"),
]


@pytest.mark.parametrize("label, change, file_name, field, words", RIG_CASES, ids=[c[0] for c in RIG_CASES])
def test_bad_rig_files_name_file_and_field_and_change_no_output(good_rig, tmp_path, label, change, file_name,
                                                               field, words):
    from pipeline.actuators import identify

    rig = tmp_path / "rig"
    rig.mkdir()
    bad = rig / file_name
    shutil.copy(good_rig, bad)
    with netCDF4.Dataset(bad, "a") as nc:
        change(nc)
    previous = _previous_generation(tmp_path, ["act/identified.json", "act/fits.nc", "metrics/actuators.json",
                                               "plots/identify/flap4.png"])
    cfg = OmegaConf.merge(compose_config(), {
        "actuators": {"flaps": [bad.stem]},
        "paths": {"rig": str(rig), "actuators": str(tmp_path / "act"), "metrics": str(tmp_path / "metrics"),
                  "plots": str(tmp_path / "plots")}})
    with pytest.raises(InputError) as error:
        identify.run(cfg)
    message = str(error.value)
    assert message.startswith(str(bad)) and f"field '{field}'" in message and words in message, message
    if label == "mislabelled flap":
        assert "flap2" in message and "flap4" in message   # finding 5: both names
    _assert_untouched(tmp_path, previous, {f"rig/{file_name}"})


# ==== campaign files ============================================================================================
FS = 500.0


def _campaign_run(run_id, frequency=8.6, controller="none", repeat=1, airspeed=30.0, generators=1, kind="harmonic",
                  schedule=()):
    from pipeline.windtunnel.campaign import SIGNAL_UNITS, CampaignRun, RunMeta

    t = np.arange(1500) / FS
    signals = {name: np.zeros(t.size) for name in SIGNAL_UNITS}
    signals["Mx"] = 80.0 * np.sin(2 * np.pi * frequency * t)
    meta = RunMeta(generators=generators, frequency_hz=frequency, airspeed_ms=airspeed, controller=controller,
                   repeat=repeat, sample_rate_hz=FS, source="measured", kind=kind, schedule=tuple(schedule))
    return CampaignRun(run_id=run_id, meta=meta, time=t, signals=signals)


def _write(path, runs):
    from pipeline.windtunnel.campaign import write_campaign

    write_campaign(path, runs, {"source": "measured", "campaign": "fuzz"})
    return path


FATAL_CAMPAIGNS = [
    # (id, change, field, words): the whole file is refused
    ("no format_version", lambda nc: nc.delncattr("format_version"), "format_version", "missing"),
    ("format_version 9.9", lambda nc: nc.setncattr("format_version", "9.9"), "format_version", "'9.9'"),
    ("foreign format_name", lambda nc: nc.setncattr("format_name", "daq-export"), "format_name",
     "gla-windtunnel-campaign"),
    ("every run broken", lambda nc: [nc.groups[g].variables["Mx"].setncattr("units", "kN") for g in nc.groups],
     "(runs)", "at least one valid run"),
]


@pytest.mark.parametrize("label, change, field, words", FATAL_CAMPAIGNS, ids=[c[0] for c in FATAL_CAMPAIGNS])
def test_bad_campaign_files_stop_compare_and_change_no_output(tmp_path, label, change, field, words):
    from pipeline.windtunnel import compare

    bad = _write(tmp_path / "campaign.nc", [_campaign_run("r1", repeat=1), _campaign_run("r2", repeat=2)])
    with netCDF4.Dataset(bad, "a") as nc:
        change(nc)
    previous = _previous_generation(tmp_path, ["compare/sweep.nc", "compare/time_histories.nc",
                                               "metrics/compare.json", "plots/compare/fig14_sequential.png"])
    cfg = OmegaConf.merge(compose_config(), {"compare": {"campaign": str(bad)}, "paths": {
        "compare": str(tmp_path / "compare"), "metrics": str(tmp_path / "metrics"), "plots": str(tmp_path / "plots")}})
    params = tmp_path / "params.yaml"
    OmegaConf.save(cfg, params)
    with pytest.raises(InputError) as error:
        compare.run(params)
    message = str(error.value)
    assert message.startswith(str(bad)) and f"field '{field}'" in message and words in message, message
    _assert_untouched(tmp_path, previous, {"campaign.nc", "params.yaml"})


def _run_attr(run, name, value):
    def change(nc):
        nc.groups[run].setncattr(name, value)
    return change


def _run_samples(run, variable, fn):
    def change(nc):
        var = nc.groups[run].variables[variable]
        var[:] = fn(np.array(var[:]))
    return change


PER_RUN_CAMPAIGNS = [
    # (id, change, field, words): run 'bad' is reported and skipped, 'good' kept
    ("generators 1.5", _run_attr("bad", "generators", 1.5), "generators", "positive integer"),
    ("airspeed as text", _run_attr("bad", "airspeed_ms", "thirty"), "airspeed_ms", "positive airspeed"),
    ("negative frequency", _run_attr("bad", "frequency_hz", -8.6), "frequency_hz", "positive"),
    ("repeat 0", _run_attr("bad", "repeat", 0), "repeat", "counted from 1"),
    ("unknown source", _run_attr("bad", "source", "cfd"), "source", "measured"),
    ("schedule not JSON", _run_attr("bad", "schedule", "[{t_s: 5"), "schedule", "JSON list"),
    ("schedule entry without time", _run_attr("bad", "schedule", '[{"controller": "flap4"}]'), "schedule[0]",
     "t_s"),
    ("unknown schedule event", _run_attr("bad", "schedule", '[{"t_s": 1.0, "event": "gust_off"}]'), "schedule[0]",
     "rate_limit"),
    ("switching controller without schedule", _run_attr("bad", "controller", "none>flap4"), "schedule",
     "controller entries"),
    ("NaN in Mx", _run_samples("bad", "Mx", lambda a: _entry(a, 10, np.nan)), "Mx", "finite"),
    ("acceleration in g", lambda nc: nc.groups["bad"].variables["acc_5a"].setncattr("units", "g"), "acc_5a.units",
     "m/s^2"),
    ("time at another rate", _run_samples("bad", "time", lambda a: a * 2.0), "time", "sample_rate_hz"),
]


@pytest.mark.parametrize("label, change, field, words", PER_RUN_CAMPAIGNS, ids=[c[0] for c in PER_RUN_CAMPAIGNS])
def test_a_bad_run_is_reported_by_name_and_field_and_skipped(tmp_path, label, change, field, words):
    from pipeline.windtunnel.campaign import read_campaign

    path = _write(tmp_path / "campaign.nc", [_campaign_run("good", repeat=1), _campaign_run("bad", repeat=2)])
    with netCDF4.Dataset(path, "a") as nc:
        change(nc)
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    campaign = read_campaign(path)
    assert [r.run_id for r in campaign.runs] == ["good"]
    (error,) = campaign.rejected
    assert error.source == f"{path}:/bad" and error.field == field and words in str(error), str(error)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign.nc"]


def test_duplicate_runs_are_both_rejected_each_naming_the_other(tmp_path):
    """Finding 6: two runs of one test point with the same repeat index were averaged in silently."""
    from pipeline.windtunnel.campaign import read_campaign

    path = _write(tmp_path / "campaign.nc", [_campaign_run("run_a", repeat=1), _campaign_run("run_b", repeat=1),
                                             _campaign_run("run_c", repeat=2)])
    campaign = read_campaign(path)
    assert [r.run_id for r in campaign.runs] == ["run_c"]
    messages = {e.source.rsplit("/", 1)[-1]: str(e) for e in campaign.rejected}
    assert set(messages) == {"run_a", "run_b"}
    assert "'run_b'" in messages["run_a"] and "'run_a'" in messages["run_b"]
    assert all("repeat 1" in m for m in messages.values())


@pytest.mark.parametrize("run, field, words", [
    (dict(airspeed=40.0), "airspeed_ms", "flow.airspeed_ms = 30"),
    (dict(generators=3), "generators", "calibrated"),
    (dict(controller="lqg_flaps34"), "controller", "lqg_flaps34"),
    (dict(kind="sequential_activation", controller="none>flap5",
          schedule=({"t_s": 0.0, "controller": "none"}, {"t_s": 1.0, "controller": "flap5"})), "controller", "flap5"),
], ids=["other airspeed", "three generators", "unknown controller", "unknown scheduled controller"])
def test_compare_skips_runs_it_cannot_simulate_instead_of_aborting(tmp_path, run, field, words):
    """Finding 6: one run at another airspeed or with an unknown controller aborted the whole campaign."""
    from pipeline.windtunnel.campaign import read_campaign
    from pipeline.windtunnel.compare import screen_runs

    policies = tmp_path / "policies"
    (policies / "flap4").mkdir(parents=True)
    cfg = OmegaConf.merge(compose_config(), {"paths": {"policies": str(policies)}})
    (policies / "flap4" / cfg.compare.policy_file).write_bytes(b"")
    path = _write(tmp_path / "campaign.nc", [_campaign_run("good", controller="flap4"),
                                             _campaign_run("odd", repeat=2, **run)])
    screened = screen_runs(read_campaign(path), cfg)
    assert [r.run_id for r in screened.runs] == ["good"]
    (error,) = screened.rejected
    assert error.source.endswith(":/odd") and error.field == field and words in str(error), str(error)


# ==== config values the stages check ===========================================================================
CONFIG_CASES = [
    # (id, overrides, key the message starts with)
    # both keys are wrong: the schema (pipeline/settings) names the first it checks
    ("negative airspeed", ["flow.airspeeds_ms=[-30.0]", "flow.airspeed_ms=-30.0"], "flow.airspeed"),
    ("zero airspeed", ["flow.airspeeds_ms=[0.0,30.0]"], "flow.airspeeds_ms"),
    ("airspeed as text", ["flow.airspeeds_ms=[thirty]"], "flow.airspeeds_ms"),
    ("design airspeed not assembled", ["flow.airspeeds_ms=[40.0,50.0]"], "flow.airspeeds_ms"),
    ("duplicate airspeeds", ["flow.airspeeds_ms=[30.0,30.0]"], "flow.airspeeds_ms"),
    ("zero density", ["flow.air_density_kgm3=0"], "flow.air_density_kgm3"),
    # (a number in quotes, '0.001', is read as the number by the typed schema)
    ("dt as text", ["model.dt_s=fast"], "model.dt_s"),
    ("zero actuator time constant", ["model.actuator_time_constant_s=0"], "model.actuator_time_constant_s"),
    ("negative stability airspeed", ["model.stability.airspeed_min_ms=-10"], "model.stability.airspeed_min_ms"),
    ("stability range reversed", ["model.stability.airspeed_max_ms=5"], "model.stability.airspeed_max_ms"),
    ("zero stability step", ["model.stability.airspeed_step_ms=0"], "model.stability.airspeed_step_ms"),
    ("damping tolerance 0.5", ["model.stability.damping_tolerance=0.5"], "model.stability.damping_tolerance"),
    ("sensor filter above Nyquist", ["model.sensor_filter.cutoff_hz=600"], "model.sensor_filter.cutoff_hz"),
    ("negative lag pole", ["model.rfa.lag_poles=[-0.1,0.5]"], "model.rfa"),
    ("source file pointing at the demonstrator", ["model.source=file"], "paths.raw_matrices"),
    # issue 23: combinations that cannot work
    ("own file inside the demonstrator's folder",
     ["model.source=file", "paths.raw_matrices=${paths.demonstrator_matrices}.mine.mat"], "paths.raw_matrices"),
    ("batch larger than the buffer", ["train.sac.batch_size=500000"], "train.sac.batch_size"),
    ("buffer beyond the machine's memory", ["train.sac.buffer_size=10000000000000"], "train.sac.buffer_size"),
    ("episodes beyond any machine", ["train.sac.episodes=1000000000"], "train.sac.episodes"),
]


@pytest.mark.parametrize("label, overrides, key", CONFIG_CASES, ids=[c[0] for c in CONFIG_CASES])
def test_bad_assemble_config_names_the_key_and_changes_no_output(good_raw, tmp_path, label, overrides, key):
    from pipeline.model import assemble

    previous = _previous_generation(tmp_path, ["models/ase_30ms.nc", "metrics/model.json"])
    with pytest.raises(ConfigError) as error:   # at composition (pipeline/settings) or in the stage
        assemble.run(compose_config(TINY + [
            f"paths.demonstrator_matrices={good_raw}", f"paths.models={tmp_path}/models",
            f"paths.metrics={tmp_path}/metrics", f"paths.plots={tmp_path}/plots", *overrides]))
    assert str(error.value).startswith(key), str(error.value)
    _assert_untouched(tmp_path, previous, set())


WING_CASES = [
    ("no modes", ["wing.structure.n_modes=0"], "wing.structure"),
    ("negative damping", ["wing.structure.modal_damping=-0.01"], "wing.structure"),
    ("negative chord", ["wing.stations.chord_m=[0.45,-0.3,0.22]"], "wing.stations"),
    ("centre of gravity off the chord", ["wing.stations.centre_of_gravity=[0.43,1.4,0.43]"], "wing.stations"),
    ("k table not from 0", ["wing.aero.reduced_frequencies=[0.1,0.2,0.4]"], "wing.aero"),
]


@pytest.mark.parametrize("label, overrides, key", WING_CASES, ids=[c[0] for c in WING_CASES])
def test_bad_wing_config_stops_the_demonstrator_before_it_writes(tmp_path, label, overrides, key):
    from pipeline.model import demonstrator

    previous = _previous_generation(tmp_path, ["demo/matrices.mat", "metrics/demonstrator.json"])
    with pytest.raises(ConfigError) as error:   # at composition (pipeline/settings) or in the stage
        demonstrator.build_raw_matrices(compose_config(TINY + [
            f"paths.demonstrator_matrices={tmp_path}/demo/matrices.mat", f"paths.metrics={tmp_path}/metrics",
            *overrides]))
    assert str(error.value).startswith(key), str(error.value)
    _assert_untouched(tmp_path, previous, set())


# ==== issue 23: a missing input is exit status 5 in every reader (README: "missing input") =====================
def _missing_raw(tmp_path):
    from pipeline.model import assemble

    missing = tmp_path / "nowhere.mat"
    cfg = compose_config(TINY + ["model.source=file", f"paths.raw_matrices={missing}",
                                 f"paths.models={tmp_path}/models", f"paths.metrics={tmp_path}/metrics",
                                 f"paths.plots={tmp_path}/plots"])
    return missing, lambda: assemble.run(cfg)


def _missing_rig(tmp_path):
    from pipeline.actuators import identify

    (tmp_path / "rig").mkdir()
    cfg = OmegaConf.merge(compose_config(), {"actuators": {"flaps": ["flap4"]}, "paths": {
        "rig": str(tmp_path / "rig"), "actuators": str(tmp_path / "act"), "metrics": str(tmp_path / "metrics"),
        "plots": str(tmp_path / "plots")}})
    return tmp_path / "rig" / "flap4.nc", lambda: identify.run(cfg)


def _missing_campaign(tmp_path):
    from pipeline.windtunnel import compare

    missing = tmp_path / "campaign.nc"
    cfg = OmegaConf.merge(compose_config(), {"compare": {"campaign": str(missing)}, "paths": {
        "compare": str(tmp_path / "compare"), "metrics": str(tmp_path / "metrics"), "plots": str(tmp_path / "plots")}})
    params = tmp_path / "params.yaml"
    OmegaConf.save(cfg, params)
    return missing, lambda: compare.run(params)


def _missing_model(tmp_path):
    from pipeline.io.ase_model import load_ase_model

    missing = tmp_path / "models" / "ase_30ms.nc"
    return missing, lambda: load_ase_model(missing)


@pytest.mark.parametrize("case", [_missing_raw, _missing_rig, _missing_campaign, _missing_model],
                         ids=["raw matrices", "rig file", "campaign", "ASE model"])
def test_a_missing_input_is_exit_status_5_naming_the_file(tmp_path, case):
    from pipeline.io.stage import error_lines, exit_status

    missing, run = case(tmp_path)
    with pytest.raises(InputError) as error:
        run()
    lines = error_lines("stage", error.value)
    assert exit_status(error.value) == 5 and str(missing) in lines[0] and "no such file" in lines[0], lines
    assert lines[1].startswith("  hint: run the stage that writes it first")


# ==== issue 23: rig data that would ruin the identification ====================================================
def _identify_rig(tmp_path, files: dict[str, Path]):
    """Run identify on the rig folder ``tmp_path/rig`` holding ``files`` (flap -> file); returns the error."""
    from pipeline.actuators import identify

    previous = _previous_generation(tmp_path, ["act/identified.json", "metrics/actuators.json"])
    cfg = OmegaConf.merge(compose_config(), {"actuators": {"flaps": list(files)}, "paths": {
        "rig": str(tmp_path / "rig"), "actuators": str(tmp_path / "act"), "metrics": str(tmp_path / "metrics"),
        "plots": str(tmp_path / "plots")}})
    with pytest.raises(InputError) as error:
        identify.run(cfg)
    _assert_untouched(tmp_path, previous, {f"rig/{p.name}" for p in files.values()})
    return error.value


def _rig_copy(good_rig, tmp_path, flap="flap4") -> Path:
    (tmp_path / "rig").mkdir(exist_ok=True)
    path = tmp_path / "rig" / f"{flap}.nc"
    shutil.copy(good_rig, path)
    if flap != "flap4":
        with netCDF4.Dataset(path, "a") as nc:
            nc.setncattr("flap", flap)
    return path


def test_fill_values_in_rig_samples_are_missing_samples_not_numbers(good_rig, tmp_path):
    """The rig reader turned masking off: _FillValue samples (9.97e36) counted as finite deflections, while the
    campaign reader rejected the same thing."""
    path = _rig_copy(good_rig, tmp_path)
    with netCDF4.Dataset(path, "a") as nc:
        nc.groups["frf"].variables["laser"][100:110] = netCDF4.default_fillvals["f8"]
    error = _identify_rig(tmp_path, {"flap4": path})
    assert error.source == str(path) and error.field == "frf/laser" and "10 fill-value (masked)" in str(error), \
        str(error)


def test_a_clipped_laser_is_refused_naming_test_and_channel(good_rig, tmp_path):
    """A laser clipped at +-0.6 deg was identified with exit 0: scaling 0.233, position limit 0.81 deg, tau 5.6 ms."""
    path = _rig_copy(good_rig, tmp_path)
    with netCDF4.Dataset(path, "a") as nc:
        for group in nc.groups.values():
            laser = group.variables["laser"]
            laser[:] = np.clip(np.array(laser[:]), -np.radians(0.6), np.radians(0.6))
    error = _identify_rig(tmp_path, {"flap4": path})
    assert error.source == str(path) and error.field == "frf/laser", str(error)
    assert "unclipped" in str(error) and "exactly at 0.6 deg" in str(error).replace("-0.6", "0.6")


def test_one_flaps_record_filed_as_another_flaps_is_refused_naming_both(good_rig, tmp_path):
    flap4 = _rig_copy(good_rig, tmp_path)
    flap3 = _rig_copy(good_rig, tmp_path, "flap3")          # flap4's samples, relabelled
    error = _identify_rig(tmp_path, {"flap3": flap3, "flap4": flap4})
    assert error.source == str(flap4) and str(flap3) in str(error) and "copy" in str(error), str(error)


def test_identified_parameters_outside_the_physical_bounds_name_file_and_parameter(good_rig, tmp_path):
    path = _rig_copy(good_rig, tmp_path)
    with netCDF4.Dataset(path, "a") as nc:          # a laser calibrated in the wrong unit: half the deflection
        for group in nc.groups.values():
            group.variables["laser"][:] = 0.5 * np.array(group.variables["laser"][:])
    error = _identify_rig(tmp_path, {"flap4": path})
    assert error.source == str(path) and error.field == "identified scaling", str(error)
    assert "identify.bounds.scaling" in str(error) and float(error.found) == pytest.approx(0.5, abs=0.03)


# ==== issue 23: matrices that cannot describe a wing ===========================================================
def _imaginary_times_10(d):
    q = np.array(d["Qjj"])
    d["Qjj"] = q.real + 10j * q.imag


def _flap_without_effect(d):
    """Flap 1's downwash columns zeroed (a panel_flap table pointing at no panel does the same)."""
    for name in ("D1jc", "D2jc"):
        a = np.array(d[name], dtype=float)
        a[:, 0] = 0.0
        d[name] = a


def _first_reduced_frequencies(n):
    def change(d):
        d["kred"] = np.array(d["kred"]).ravel()[:n]
        d["Qjj"] = np.array(d["Qjj"])[:n]
    return change


MODEL_CASES = [
    # (id, change, extra overrides, field the message names, words): each one was accepted or an internal error
    ("huge Kff", _edit("Kff", lambda a: a * 1e150), [], "Kff", "8.626e+75 Hz for mode 1"),
    ("zero Kff", _edit("Kff", lambda a: a * 0.0), [], "Kff", "0 Hz for mode 1 of 8"),
    ("huge Qjj", _edit("Qjj", lambda a: a * 1e150), [], "Qjj, PHIgf (gust -> WRBM)", "model.sanity.wrbm_p2p_nm"),
    ("huge PHIgf", _edit("PHIgf", lambda a: a * 1e150), [], "Qjj, PHIgf, D1jc, D2jc, D1jg, D2jg, Skj, kred",
     "(check PHIgf)"),
    ("a flap without effect", _flap_without_effect, [], "D1jc, D2jc, panel_flap (flap -> WRBM)", "found 0 for flap1"),
    ("too few reduced frequencies", _first_reduced_frequencies(3), [], "kred",
     "at least 3 reduced frequencies above 0 for the 4 lag terms"),
    ("RFA error above the bound", _imaginary_times_10, [], "Qjj (rational function approximation)",
     "model.rfa.max_rel_error = 0.08"),
    ("unstable design model", _imaginary_times_10, ["model.rfa.max_rel_error=1.0"],
     "the ASE model at the design airspeed flow.airspeed_ms = 30 m/s", "model.sanity.allow_unstable_design=true"),
]


@pytest.mark.parametrize("label, change, overrides, field, words", MODEL_CASES, ids=[c[0] for c in MODEL_CASES])
def test_matrices_that_cannot_describe_a_wing_stop_assemble_naming_file_and_matrix(good_raw, tmp_path, label, change,
                                                                                 overrides, field, words):
    from pipeline.io.stage import exit_status
    from pipeline.model import assemble

    data = _mat(good_raw)
    change(data)
    bad = tmp_path / "mywing.mat"
    savemat(bad, data)
    previous = _previous_generation(tmp_path, ["models/ase_30ms.nc", "metrics/model.json"])
    cfg = compose_config(TINY + ["model.source=file", f"paths.raw_matrices={bad}", f"paths.models={tmp_path}/models",
                                 f"paths.metrics={tmp_path}/metrics", f"paths.plots={tmp_path}/plots", *overrides])
    with pytest.raises(InputError) as error:
        assemble.run(cfg)
    message = str(error.value)
    assert message.startswith(str(bad)) and f"field '{field}'" in message and words in message, message
    assert exit_status(error.value) == 4
    _assert_untouched(tmp_path, previous, {"mywing.mat"})


def test_an_unstable_design_model_is_accepted_on_purpose_with_the_switch(good_raw, tmp_path):
    """Users who study unstable plants (flutter suppression) say so: model.sanity.allow_unstable_design."""
    from pipeline.model import assemble

    data = _mat(good_raw)
    _imaginary_times_10(data)
    bad = tmp_path / "mywing.mat"
    savemat(bad, data)
    metrics = assemble.run(compose_config(TINY + [
        "model.source=file", f"paths.raw_matrices={bad}", f"paths.models={tmp_path}/models",
        f"paths.metrics={tmp_path}/metrics", f"paths.plots={tmp_path}/plots", "model.rfa.max_rel_error=1.0",
        "model.sanity.allow_unstable_design=true"]))
    assert metrics["rfa_max_rel_error"] > 0.08 and (tmp_path / "models" / "ase_30ms.nc").exists()
