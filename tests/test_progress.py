"""Progress of long stages: log lines on stderr in a plain process, none under CI."""

from __future__ import annotations

import os
import subprocess
import re
import sys

import pytest

from pipeline.config import REPO_ROOT

_SCRIPT = "from pipeline.progress import progress\nfor _ in progress(range(3), 'designs', 'demo', every_s=0): pass\n"


def _run(**env) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if k not in ("CI", "GLA_PROGRESS")}
    return subprocess.run([sys.executable, "-c", _SCRIPT], cwd=REPO_ROOT, env={**base, **env},
                          capture_output=True, text=True, check=True, stdin=subprocess.DEVNULL)


def test_a_stage_process_reports_progress_on_stderr_and_is_quiet_under_ci():
    lines = _run().stderr.splitlines()
    assert re.match(r"\d\d:\d\d:\d\d demo: designs: 1/3, ", lines[0])
    assert re.match(r"\d\d:\d\d:\d\d demo: designs: 3/3, .*, done$", lines[-1])
    assert len(lines) == 3            # one per item (every_s=0); the last says done, no repeated closing line
    assert _run(CI="true").stderr == ""
    assert " demo: designs: 3/3" in _run(CI="true", GLA_PROGRESS="1").stderr.splitlines()[-1]
    assert _run(GLA_PROGRESS="0").stderr == ""


def test_the_eta_waits_for_the_first_tenth_and_then_ignores_the_warm_up():
    """A slow start (compilation: the first tenth took 50 s) does not inflate the estimate: after it, 10 units per
    second for the rest of the work."""
    from pipeline.progress import Eta, eta_text

    eta = Eta(total=1000, start=0.0)
    assert eta(50, now=25.0) is None and eta_text(None) == "ETA after the first tenth"
    assert eta(100, now=50.0) == pytest.approx(900 / 2.0)      # only the overall rate is known yet
    assert eta(200, now=60.0) == pytest.approx(80.0)          # 100 units in 10 s since the tenth: 800 left
    assert eta_text(80.0) == "ETA 80 s"


def test_stage_logs_have_one_format(capsys, monkeypatch):
    """One format for every record of a stage process; libraries' INFO stays hidden. Progress shown explicitly
    (CI sets ``CI``, which would hide the INFO lines), and the process's logging put back afterwards."""
    import logging

    from pipeline import progress as progress_module
    from pipeline.progress import configure, logger

    monkeypatch.setenv("GLA_PROGRESS", "1")
    root, package = logging.getLogger(), logging.getLogger("pipeline")
    saved = (root.handlers[:], root.level, package.handlers[:], package.level, package.propagate,
             {name: logging.getLogger(name).level for name in ("assemble", "demonstrator")},
             progress_module._configured)
    try:
        _check_one_format(capsys, configure, logger)
    finally:
        root.handlers[:], root.level = saved[0], saved[1]
        package.handlers[:], package.level, package.propagate = saved[2], saved[3], saved[4]
        for name, level in saved[5].items():
            logging.getLogger(name).setLevel(level)
        progress_module._configured = saved[6]


def _check_one_format(capsys, configure, logger):
    import logging

    configure("verify")
    logger("verify").info("scenario %d of %d", 1, 8)
    logging.getLogger("assemble").info("stability: stable")
    logging.getLogger("mlflow.store").info("library chatter")
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and all(re.fullmatch(r"\d\d:\d\d:\d\d verify: .+", line) for line in lines), lines
