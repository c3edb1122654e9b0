"""A user's matrices are never a stage's output (issue 14, finding 1).

``model.source`` chooses the raw matrices: the demonstrator writes only its own path, ``dvc.yaml`` has no
demonstrator stage with ``model.source=file``, and the README's own-matrices recipe leaves the user's file
byte-identical. The end-to-end run of the recipe on the tiny profile is marked slow.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.config import REPO_ROOT, compose_config, write_params
from pipeline.io.errors import ConfigError
from pipeline.model import assemble, demonstrator


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _dvc_stages(tmp_path: Path, overrides: list[str], monkeypatch) -> dict[str, tuple[list[str], list[str]]]:
    """``{stage: (deps, outs)}`` of the project's dvc.yaml rendered by DVC with the composed ``overrides``."""
    from dvc.repo import Repo

    root = tmp_path / "dvc"
    root.mkdir()
    monkeypatch.chdir(root)
    shutil.copy(REPO_ROOT / "dvc.yaml", root / "dvc.yaml")
    write_params(overrides, root / "params.yaml")
    Repo.init(str(root), no_scm=True)
    repo = Repo(str(root))
    try:
        return {s.addressing: ([str(d.def_path) for d in s.deps], [str(o.def_path) for o in s.outs])
                for s in repo.index.stages}
    finally:
        repo.close()


def test_dvc_yaml_has_no_demonstrator_stage_with_model_source_file(tmp_path, monkeypatch):
    stages = _dvc_stages(tmp_path, ["model.source=file", "paths.raw_matrices=data/raw/mywing.mat"], monkeypatch)
    assert not [name for name in stages if name.startswith("demonstrator")]
    assert "data/raw/mywing.mat" in stages["assemble"][0]
    for name in ("windtunnel", "controllers"):
        assert "data/raw/mywing.mat" in stages[name][0]
        assert "data/raw/demonstrator/matrices.mat" not in stages[name][0]
    assert not [name for name, (_, outs) in stages.items() if "data/raw/mywing.mat" in outs]


def test_dvc_yaml_by_default_builds_the_demonstrator_into_its_own_path(tmp_path, monkeypatch):
    stages = _dvc_stages(tmp_path, [], monkeypatch)
    assert stages["demonstrator@matrices"][1] == ["data/raw/demonstrator/matrices.mat",
                                                  "metrics/summaries/demonstrator.json", "metrics/demonstrator.json"]
    assert "data/raw/demonstrator/matrices.mat" in stages["assemble"][0]


def _tiny(tmp_path: Path, *overrides: str):
    return compose_config(["+profile=ci", f"paths.demonstrator_matrices={tmp_path}/demo/matrices.mat",
                           f"paths.models={tmp_path}/models", f"paths.metrics={tmp_path}/metrics",
                           f"paths.plots={tmp_path}/plots", *overrides])


@pytest.fixture(scope="module")
def tiny_demonstrator_file(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("demo")
    path = demonstrator.build_raw_matrices(_tiny(root))
    assert sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()) == \
        ["demo/matrices.mat", "metrics/demonstrator.json", "metrics/summaries/demonstrator.json",
         "metrics/timings/demonstrator.json"]  # its own path,
    # its metrics and its wall time, nothing else
    return path


def test_the_demonstrator_refuses_model_source_file_and_leaves_the_users_file_alone(tmp_path,
                                                                                      tiny_demonstrator_file):
    user = tmp_path / "mywing.mat"
    shutil.copy(tiny_demonstrator_file, user)
    before = _sha(user)
    cfg = _tiny(tmp_path, "model.source=file", f"paths.raw_matrices={user}")
    with pytest.raises(ConfigError, match="model.source"):
        demonstrator.build_raw_matrices(cfg)
    assert _sha(user) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mywing.mat"]


@pytest.mark.parametrize("overrides, key", [
    (["paths.raw_matrices={user}"], "paths.raw_matrices"),                   # a user's file, source demonstrator
    (["model.source=file", "paths.raw_matrices={demo}"], "paths.raw_matrices"),  # file = the demonstrator's own
    (["model.source=nastran"], "model.source"),
], ids=["users-file-with-source-demonstrator", "source-file-pointing-at-the-demonstrator", "unknown-source"])
def test_assemble_refuses_a_matrices_path_that_disagrees_with_model_source(tmp_path, tiny_demonstrator_file,
                                                                         overrides, key):
    user = tmp_path / "mywing.mat"
    shutil.copy(tiny_demonstrator_file, user)
    overrides = [o.format(user=user, demo=tmp_path / "demo" / "matrices.mat") for o in overrides]
    if overrides[0] == "model.source=nastran":
        # the derived foreach list cannot be composed for an unknown source; the stage still names the key
        cfg = _tiny(tmp_path)
        cfg.model.source = "nastran"
    else:
        cfg = _tiny(tmp_path, *overrides)
    with pytest.raises(ConfigError) as error:
        assemble.run(cfg)
    assert str(error.value).startswith(key)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mywing.mat"]


def test_assemble_runs_on_a_copy_of_the_demonstrators_file_and_leaves_it_byte_identical(tmp_path,
                                                                                       tiny_demonstrator_file):
    import xarray as xr

    user = tmp_path / "mywing.mat"
    shutil.copy(tiny_demonstrator_file, user)
    before = _sha(user)
    cfg = _tiny(tmp_path, "model.source=file", f"paths.raw_matrices={user}")
    metrics = assemble.run(cfg)
    assert _sha(user) == before
    assert metrics["flutter_status"] in ("none_in_range", "found")
    with xr.open_dataset(tmp_path / "models" / "ase_30ms.nc") as model:
        assert model.attrs["raw_matrices"] == str(user)
    assert not (tmp_path / "demo").exists()


def _recipe_lines() -> list[str]:
    text = (REPO_ROOT / "README.md").read_text()
    block = re.search(r"<!-- own-matrices recipe.*?-->\s*```bash\n(.*?)```", text, re.S)
    assert block, "README.md lost its own-matrices recipe block"
    return [line.strip() for line in block.group(1).splitlines() if line.strip()]


def test_readme_recipe_names_the_source_and_the_file():
    lines = _recipe_lines()
    assert lines[0].startswith("cp ") and lines[0].endswith("data/raw/mywing.mat")
    assert "model.source=file" in lines[1] and "paths.raw_matrices=data/raw/mywing.mat" in lines[1]
    assert lines[-1] == "dvc repro"


@pytest.mark.slow
def test_readme_recipe_followed_literally_on_the_tiny_profile(tmp_path):
    """The README's lines, on a copy of the demonstrator's file, in a scratch copy of this checkout (as
    .ci/run does) with the tiny profile appended to the compose line: the user's file stays byte-identical
    and the whole pipeline runs on it (a few minutes)."""
    from pipeline.tools.checkout_copy import project_copy

    copy = project_copy(tmp_path / "checkout")
    env = {**os.environ, "PYTHONPATH": str(copy), "MLFLOW_DISABLE_TELEMETRY": "true"}

    def sh(command: str):
        subprocess.run(command, shell=True, cwd=copy, env=env, check=True)

    sh(f"{sys.executable} -m pipeline.config compose +profile=ci && dvc repro demonstrator")
    first, compose, *rest = _recipe_lines()
    sh(first.replace("/path/to/mywing.mat", "data/raw/demonstrator/matrices.mat"))
    user = copy / "data/raw/mywing.mat"
    before = _sha(user)
    sh(compose.replace("python", sys.executable, 1) + " +profile=ci")
    for line in rest:
        sh(line)
    assert _sha(user) == before
    stages = subprocess.run(["dvc", "stage", "list", "--name-only"], cwd=copy, env=env, check=True,
                            capture_output=True, text=True).stdout.split()
    assert "assemble" in stages and not [s for s in stages if s.startswith("demonstrator")]
    assert (copy / "data/report/report.html").exists()
    import xarray as xr

    with xr.open_dataset(copy / "data/models/ase_30ms.nc") as model:
        assert model.attrs["raw_matrices"] == "data/raw/mywing.mat"
    status = subprocess.run(["dvc", "status", "--quiet"], cwd=copy, env=env)
    assert status.returncode == 0
