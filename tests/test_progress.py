"""Progress of long stages: log lines on stderr in a plain process, none under CI."""

from __future__ import annotations

import os
import subprocess
import sys

from pipeline.config import REPO_ROOT

_SCRIPT = "from pipeline.progress import progress\nfor _ in progress(range(3), 'designs', 'demo', every_s=0): pass\n"


def _run(**env) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if k not in ("CI", "GLA_PROGRESS")}
    return subprocess.run([sys.executable, "-c", _SCRIPT], cwd=REPO_ROOT, env={**base, **env},
                          capture_output=True, text=True, check=True, stdin=subprocess.DEVNULL)


def test_a_stage_process_reports_progress_on_stderr_and_is_quiet_under_ci():
    lines = _run().stderr.splitlines()
    assert lines[0].startswith("[demo] designs: 1/3, ") and lines[-1].startswith("[demo] designs: 3/3, ")
    assert len(lines) == 4            # one per item (every_s=0) and the closing line
    assert _run(CI="true").stderr == ""
    assert _run(CI="true", GLA_PROGRESS="1").stderr.splitlines()[-1].startswith("[demo] designs: 3/3")
    assert _run(GLA_PROGRESS="0").stderr == ""
