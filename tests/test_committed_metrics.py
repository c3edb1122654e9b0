"""The committed default run reproduces: after ``dvc repro`` of the committed config, re-running the verify stage
on the workspace's models and policies gives the committed ``metrics/verify.json`` (wall-time keys aside).

Slow and needs the default run's outputs in the workspace: ``dvc repro && python -m pytest -q -m slow
tests/test_committed_metrics.py``. Without them the test is skipped with that instruction (a fresh clone has no
``data/policies``). It writes only to a temporary directory.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import PARAMS_FILE, REPO_ROOT, load_params

pytestmark = pytest.mark.slow


def _outputs_present(cfg) -> bool:
    policies = REPO_ROOT / cfg.paths.policies
    return all((policies / name / "actor_numpy.npz").exists() for name in cfg.verify.actuator_sets) and \
        (REPO_ROOT / cfg.paths.models).exists()


def _flatten(d, prefix=""):
    for key, value in d.items():
        if isinstance(value, dict):
            yield from _flatten(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def test_verify_on_the_workspace_outputs_gives_the_committed_metrics(tmp_path, monkeypatch):
    cfg = load_params(PARAMS_FILE)
    if not _outputs_present(cfg):
        pytest.skip("needs the default run's data/models and data/policies: run `dvc repro` first")
    from omegaconf import OmegaConf

    from pipeline.verification.verify import run

    monkeypatch.chdir(REPO_ROOT)
    cfg = OmegaConf.merge(cfg, OmegaConf.create({"paths": {"verify": str(tmp_path / "verify"),
                                                           "plots": str(tmp_path / "plots"),
                                                           "metrics": str(tmp_path / "metrics")}}))
    run(cfg)
    fresh = dict(_flatten(json.loads((tmp_path / "metrics" / "verify.json").read_text())))
    committed = dict(_flatten(json.loads((REPO_ROOT / "metrics" / "verify.json").read_text())))
    assert fresh.keys() == committed.keys()
    differ = [k for k in committed if not (committed[k] == fresh[k] or (
        isinstance(committed[k], float) and np.isclose(committed[k], fresh[k], rtol=1e-9, atol=0.0)))]
    assert not differ, {k: (committed[k], fresh[k]) for k in differ[:10]}
