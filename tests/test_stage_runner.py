"""The stage runner (pipeline/io/stage.py): all outputs of a stage or none, recovery after a kill, timings
outside the metrics, NaN as null, and one line plus a distinct exit status per error class."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pipeline.io.atomic import write_json
from pipeline.io.errors import ConfigError, InputError, MissingInputError
from pipeline.io.stage import (EXIT_STATUS, STAGING, Stage, StageBusyError, StageInterrupted, StageOutputError,
                               error_lines, exit_status, timings_file_name)

REPO = Path(__file__).resolve().parents[1]


def tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative path -> bytes), staging folders included."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def old_generation(root: Path) -> dict[str, bytes]:
    (root / "data/models").mkdir(parents=True)
    (root / "data/models/ase_30ms.nc").write_bytes(b"old 30")
    (root / "data/models/stale_60ms.nc").write_bytes(b"from an earlier config")
    (root / "plots/model").mkdir(parents=True)
    (root / "plots/model/fig.png").write_bytes(b"old figure")
    (root / "metrics").mkdir()
    (root / "metrics/model.json").write_text('{"old": true}\n')
    return tree(root)


def stage(root: Path, **kwargs) -> Stage:
    return Stage("assemble", dirs=[root / "data/models", root / "plots/model"], files=[root / "metrics/model.json"],
                 timings_dir=root / "metrics/timings", **kwargs)


def test_outputs_appear_together_and_replace_the_old_generation_as_a_whole(tmp_path):
    old_generation(tmp_path)
    with stage(tmp_path) as s:
        (s.out(tmp_path / "data/models") / "ase_30ms.nc").write_bytes(b"new 30")
        s.out(tmp_path / "data/models/ase_40ms.nc").write_bytes(b"new 40")
        s.out(tmp_path / "plots/model/sub/fig.png").write_bytes(b"new figure")   # a sub-folder of a declared dir
        write_json(s.out(tmp_path / "metrics/model.json"), {"n_states": 255})
        assert not (tmp_path / "data/models/ase_40ms.nc").exists()              # nothing in place before the end
        with s.timed("rfa_s"):
            pass
        s.record(scenario_wall_s={"chirp": 1.0})
    files = tree(tmp_path)
    assert sorted(files) == ["data/models/ase_30ms.nc", "data/models/ase_40ms.nc", "metrics/model.json",
                             "metrics/timings/assemble.json", "plots/model/sub/fig.png"]
    assert files["data/models/ase_30ms.nc"] == b"new 30"                         # and the stale file is gone
    timings = json.loads(files["metrics/timings/assemble.json"])
    assert timings["stage"] == "assemble" and timings["stage_wall_s"] >= 0
    assert timings["cpu_s"] > 0 and timings["startup_s"] >= 0      # what the process cost, for bench_pipeline
    assert set(timings["parts_s"]) == {"rfa_s"} and timings["scenario_wall_s"] == {"chirp": 1.0}
    assert {"host", "pid", "platform", "started_utc", "git_commit"} <= set(timings["run"])   # provenance
    assert "wall" not in files["metrics/model.json"].decode()


def test_startup_is_the_time_since_the_process_started():
    """``startup_s`` of a process that sleeps 0.4 s first lies between 0.4 s and the wall time its parent saw
    the whole process take (psutil's ``create_time`` read ~1 s more than that on the machine of issue 24: its
    boot time has whole seconds)."""
    import time

    code = ("import time; time.sleep(0.4)\n"
            "from pipeline.io.stage import _seconds_since_process_start as since; print(since())")
    start = time.perf_counter()
    printed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    wall = time.perf_counter() - start
    assert 0.4 <= float(printed) <= wall


@pytest.mark.parametrize("failure", ["error", "interrupt", "undeclared", "missing file"])
def test_a_failure_leaves_the_old_generation_byte_for_byte_and_no_staging(tmp_path, failure):
    before = old_generation(tmp_path)
    expected = {"error": InputError, "interrupt": StageInterrupted, "undeclared": StageOutputError,
                "missing file": StageOutputError}[failure]
    with pytest.raises(expected):
        with stage(tmp_path) as s:
            s.out(tmp_path / "data/models/ase_30ms.nc").write_bytes(b"half-written")
            write_json(s.out(tmp_path / "metrics/timings/other.json") if failure == "undeclared"
                       else s.out(tmp_path / "plots/model/fig.png"), {})
            if failure == "error":
                raise InputError("data/raw/x.mat", "kred", "real numbers", "complex")
            if failure == "interrupt":
                raise StageInterrupted(15)
            if failure == "missing file":
                pass   # metrics/model.json declared but never written
            else:
                write_json(s.out(tmp_path / "metrics/model.json"), {})
    assert tree(tmp_path) == before
    assert not list(tmp_path.rglob(STAGING))


def test_a_failed_first_run_leaves_nothing_not_even_empty_folders(tmp_path):
    with pytest.raises(RuntimeError):
        with stage(tmp_path) as s:
            s.out(tmp_path / "data/models/ase_30ms.nc").write_bytes(b"x")
            raise RuntimeError("late failure")
    assert list(tmp_path.iterdir()) == []


def test_declarations_that_could_destroy_data_are_refused(tmp_path):
    with pytest.raises(StageOutputError, match="inside output"):
        Stage("x", dirs=[tmp_path / "data", tmp_path / "data/models"])
    with pytest.raises(StageOutputError, match="working directory"):
        Stage("x", dirs=[Path.cwd()])
    (tmp_path / "repo/.git").mkdir(parents=True)
    with pytest.raises(StageOutputError, match="repository"):
        Stage("x", dirs=[tmp_path / "repo"])


def killed_run(root: Path, journal: bool) -> Path:
    """The staging folders a SIGKILLed run of ``assemble`` leaves: complete staged outputs, a dead owner and,
    when it was killed while committing, the journal with the first output already moved into place."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    staged = {}
    for parent in ("data", "plots", "metrics"):
        folder = root / parent / STAGING / f"assemble.{pid}"
        folder.mkdir(parents=True)
        (folder / "owner.json").write_text(json.dumps({"pid": pid, "host": os.uname().nodename, "started": "1"}))
        staged[parent] = folder
    (staged["data"] / "models").mkdir()
    (staged["data"] / "models/ase_30ms.nc").write_bytes(b"new 30")
    (staged["plots"] / "model").mkdir()
    (staged["plots"] / "model/fig.png").write_bytes(b"new figure")
    (staged["metrics"] / "model.json").write_text('{"new": true}\n')
    (staged["metrics"] / "timings.tmp").write_text("partial")
    if journal:
        pairs = [(str(staged["data"] / "models"), str(root / "data/models")),
                 (str(staged["plots"] / "model"), str(root / "plots/model")),
                 (str(staged["metrics"] / "model.json"), str(root / "metrics/model.json"))]
        write_json(staged["data"] / "commit.json", {"stage": "assemble", "pairs": pairs})
        os.replace(root / "data/models", staged["data"] / "models.old")        # killed between the two renames
        os.replace(staged["data"] / "models", root / "data/models")
    return staged["data"]


@pytest.mark.parametrize("journal", [False, True], ids=["killed while computing", "killed while committing"])
def test_the_next_run_recovers_what_a_killed_run_left(tmp_path, journal):
    before = old_generation(tmp_path)
    killed_run(tmp_path, journal)
    with stage(tmp_path) as s:
        if journal:   # the killed run's outputs were complete: its commit is finished before this run starts
            assert (tmp_path / "plots/model/fig.png").read_bytes() == b"new figure"
            assert json.loads((tmp_path / "metrics/model.json").read_text()) == {"new": True}
            assert sorted(p.name for p in (tmp_path / "data/models").iterdir()) == ["ase_30ms.nc"]
        else:         # it was not: the old generation is untouched
            assert {k: v for k, v in tree(tmp_path).items() if STAGING not in k} == before
        assert [p.name for p in (tmp_path / "data" / STAGING).iterdir()] == [f"assemble.{os.getpid()}"]
        s.out(tmp_path / "data/models/ase_30ms.nc").write_bytes(b"newest")
        s.out(tmp_path / "plots/model/fig.png").write_bytes(b"newest")
        write_json(s.out(tmp_path / "metrics/model.json"), {})
    assert not list(tmp_path.rglob(STAGING))                                  # no temporary file survives
    assert (tmp_path / "data/models/ase_30ms.nc").read_bytes() == b"newest"


def test_a_live_run_of_the_same_stage_is_not_disturbed(tmp_path):
    folder = tmp_path / "data" / STAGING / "assemble.1"
    folder.mkdir(parents=True)
    me = {"pid": os.getpid(), "host": os.uname().nodename}   # a live process (this one) under another folder name
    (folder / "owner.json").write_text(json.dumps({**me, "pid": os.getppid(), "started": None}))
    with pytest.raises(StageBusyError, match="already running"):
        with stage(tmp_path):
            pass
    assert folder.is_dir()


def test_json_has_null_for_every_non_finite_number(tmp_path):
    path = tmp_path / "m.json"
    write_json(path, {"a": float("nan"), "b": np.float64("inf"), "c": np.array([1.0, np.nan, -np.inf]),
                      "d": {"e": [float("-inf"), 2]}, "f": np.float32(0.5), "g": np.int64(3), "h": (1, 2)})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": None, "c": [1.0, None, None], "d": {"e": [None, 2]}, "f": 0.5,
                                "g": 3, "h": [1, 2]}
    with pytest.raises(TypeError, match="complex"):
        write_json(path, {"z": np.complex128(1j)})
    assert json.loads(path.read_text())["g"] == 3                              # the failed write changed nothing


def test_timings_file_names():
    assert timings_file_name("train@flaps34") == "train_flaps34.json"
    assert timings_file_name("verify") == "verify.json"


def test_each_error_class_has_its_own_status_and_one_line():
    cases = [(ConfigError("train.sac.gamma", "gamma", "a value in (0, 1]", "1.5"), 3),
             (InputError("data/raw/m.mat", "kred", "real\nnumbers", "complex"), 4),
             (FileNotFoundError(2, "No such file or directory", "data/models/ase_30ms.nc"), 5),
             (StageOutputError("stage x wrote y"), 6), (StageBusyError("busy"), 7), (KeyboardInterrupt(), 130),
             (StageInterrupted(15), 143), (ZeroDivisionError("division by zero"), 1)]
    statuses = [exit_status(error) for error, _ in cases]
    assert statuses == [status for _, status in cases] and len(set(statuses)) == len(statuses)
    # every class its own status, the ones stage modules register too (the train stage's GatesNotPassed: 8)
    import pipeline.control.train  # noqa: F401

    assert set(statuses) - {1, 143} <= set(EXIT_STATUS.values())
    # (a missing file found by a reader, MissingInputError, shares FileNotFoundError's 5, as the README says)
    distinct = {cls: status for cls, status in EXIT_STATUS.items() if cls is not MissingInputError}
    assert len(set(distinct.values())) == len(distinct) and not {1, 2, 143} & set(EXIT_STATUS.values())
    assert EXIT_STATUS[MissingInputError] == EXIT_STATUS[FileNotFoundError] == 5
    lines = {type(e).__name__: error_lines("assemble", e) for e, _ in cases}
    assert lines["InputError"] == ["assemble: data/raw/m.mat: field 'kred': expected real numbers, found complex"]
    assert lines["ConfigError"][1].startswith("  hint: ")
    assert lines["ZeroDivisionError"] == ["assemble: internal error: ZeroDivisionError: division by zero",
                                          "  hint: rerun with GLA_DEBUG=1 for the traceback"]
    assert lines["StageInterrupted"] == ["assemble: interrupted by SIGTERM; outputs left as they were"]
    assert all(len(v) <= 2 and v[0].startswith("assemble: ") for v in lines.values())
    from omegaconf.errors import ConfigKeyError   # Hydra's and OmegaConf's own errors are configuration errors

    assert exit_status(ConfigKeyError("Missing key gama")) == 3


ENTRY = textwrap.dedent("""
    import sys
    from pipeline.io.errors import ConfigError, InputError, MissingInputError
    from pipeline.io.stage import OutputNotWritable, StageBusyError, stage_main

    def body():
        if sys.argv[1] == "config":
            raise ConfigError("train.sac.gamma", "gamma", "a value in (0, 1]", "1.5")
        if sys.argv[1] == "missing":
            open("data/models/nowhere.nc")
        if sys.argv[1] == "input":
            raise InputError("data/raw/rig/flap4.nc", "frf/laser", "finite samples", "10 fill-value samples")
        if sys.argv[1] == "missing-input":
            raise MissingInputError("data/raw/rig/flap4.nc", "(file)", "a rig-data netCDF file")
        if sys.argv[1] == "read-only":
            raise OutputNotWritable("stage demo: output metrics/model.json is read-only; nothing was replaced")
        if sys.argv[1] == "busy":
            raise StageBusyError("stage demo is already running (pid 1)")
        if sys.argv[1] == "sigint":
            raise KeyboardInterrupt
        if sys.argv[1] == "bug":
            return 1 / 0
        if sys.argv[1] == "term":
            import os, signal
            os.kill(os.getpid(), signal.SIGTERM)
        return "ok"

    print(stage_main("demo", body))
""")


@pytest.mark.parametrize("case, status", [("config", 3), ("input", 4), ("missing", 5), ("missing-input", 5),
                                          ("read-only", 6), ("busy", 7), ("sigint", 130), ("bug", 1), ("term", 143),
                                          ("ok", 0)])
def test_an_entry_point_prints_one_line_and_exits_with_the_status(tmp_path, case, status):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("GLA_DEBUG", None)
    done = subprocess.run([sys.executable, "-c", ENTRY, case], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert done.returncode == status, done.stderr
    lines = done.stderr.strip().splitlines()
    if status == 0:
        assert done.stdout.strip() == "ok" and not lines
        return
    assert 1 <= len(lines) <= 2 and lines[0].startswith("demo: ") and "Traceback" not in done.stderr
    if case == "config":
        assert "train.sac.gamma" in lines[0] and lines[1].startswith("  hint: ")
    debug = subprocess.run([sys.executable, "-c", ENTRY, case], capture_output=True, text=True, cwd=tmp_path,
                           env={**env, "GLA_DEBUG": "1"})
    assert debug.returncode == status
    assert "Traceback" in debug.stderr and debug.stderr.strip().endswith(lines[-1])


def test_sigterm_while_committing_waits_until_the_outputs_are_complete(tmp_path, monkeypatch):
    """A SIGTERM arriving between the renames of the commit is delivered after the last one: the new generation
    is complete, the interruption still ends the stage."""
    import signal

    from pipeline.io import stage as runner

    old_generation(tmp_path)
    original = runner._roll_forward

    def interrupted_roll_forward(pairs, **kwargs):
        original(pairs[:1], **kwargs)
        os.kill(os.getpid(), signal.SIGTERM)                                  # mid-commit
        original(pairs[1:], **kwargs)

    def handler(signum, frame):
        raise StageInterrupted(signum)

    monkeypatch.setattr(runner, "_roll_forward", interrupted_roll_forward)
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        with pytest.raises(StageInterrupted):
            with stage(tmp_path) as s:
                s.out(tmp_path / "data/models/ase_30ms.nc").write_bytes(b"new 30")
                s.out(tmp_path / "plots/model/fig.png").write_bytes(b"new figure")
                write_json(s.out(tmp_path / "metrics/model.json"), {"new": True})
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert sorted(tree(tmp_path)) == ["data/models/ase_30ms.nc", "metrics/model.json",
                                      "metrics/timings/assemble.json", "plots/model/fig.png"]
    assert (tmp_path / "plots/model/fig.png").read_bytes() == b"new figure"


# ---- issue 23: one generation even when the commit fails ------------------------------------------------------
def _write_new_generation(s: Stage, root: Path) -> None:
    s.out(root / "data/models/ase_30ms.nc").write_bytes(b"new 30")
    s.out(root / "plots/model/fig.png").write_bytes(b"new figure")
    write_json(s.out(root / "metrics/model.json"), {"new": True})


def test_a_rename_that_fails_mid_commit_restores_the_previous_generation(tmp_path, monkeypatch):
    """The metrics file cannot be replaced after the models folder was already swapped in (issue 23: assemble
    left new models beside old metrics): every rename made is undone, the journal is gone, exit status 6 names the
    path."""
    from pipeline.io import stage as runner

    before = old_generation(tmp_path)
    real_replace = os.replace

    def failing_replace(source, destination):
        if Path(destination) == tmp_path / "metrics/model.json" and Path(source).name == "model.json":
            raise PermissionError(13, "Permission denied", str(destination))
        return real_replace(source, destination)

    monkeypatch.setattr(runner.os, "replace", failing_replace)
    with pytest.raises(runner.OutputNotWritable) as error:
        with stage(tmp_path) as s:
            _write_new_generation(s, tmp_path)
    assert str(tmp_path / "metrics/model.json") in str(error.value) and exit_status(error.value) == 6
    assert tree(tmp_path) == before
    assert not list(tmp_path.rglob(STAGING))


def _protect(path: Path) -> None:
    """Make ``path`` unreplaceable: ``chattr +i`` as root (root ignores mode bits), ``chmod a-w`` otherwise."""
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
            pytest.skip("chattr +i is not supported here")
    else:
        path.chmod(0o555 if path.is_dir() else 0o444)


def _unprotect(path: Path) -> None:
    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(path)], capture_output=True)
    else:
        path.chmod(0o755 if path.is_dir() else 0o644)


@pytest.mark.parametrize("protected", ["metrics/model.json", "data/models", "metrics"])
def test_a_read_only_output_is_an_output_error_naming_it_before_anything_moves(tmp_path, protected):
    before = old_generation(tmp_path)
    _protect(tmp_path / protected)
    try:
        with pytest.raises(StageOutputError) as error:
            with stage(tmp_path) as s:
                _write_new_generation(s, tmp_path)
        lines = error_lines("assemble", error.value)
        assert exit_status(error.value) == 6 and str(tmp_path / protected) in lines[0], lines
        assert "internal error" not in lines[0] and lines[1].startswith("  hint: ")
    finally:
        _unprotect(tmp_path / protected)
    assert tree(tmp_path) == before
    assert not list(tmp_path.rglob(STAGING))
