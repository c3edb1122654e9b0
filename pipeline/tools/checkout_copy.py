"""This checkout as it is, in another folder: its committed history (DVC needs a git repository) with the working
tree on top (tracked files as they are now, and untracked files git does not ignore), as ``.ci/run`` makes its copy.
Used by the benchmarks and the tests that run the pipeline away from the workspace."""

from __future__ import annotations

import subprocess
from pathlib import Path

from pipeline.config import REPO_ROOT


def project_copy(target: Path, source: Path = REPO_ROOT) -> Path:
    """``source`` cloned into ``target`` and its working tree copied over the clone; returns ``target``."""
    subprocess.run(["git", "clone", "-q", "--no-local", str(source), str(target)], check=True)
    files = subprocess.run(["git", "-C", str(source), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           check=True, capture_output=True).stdout
    pack = subprocess.run(["tar", "-C", str(source), "--null", "--ignore-failed-read", "-T", "-", "-cf", "-"],
                          input=files, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-C", str(target), "-xf", "-"], input=pack, check=True)
    return target
