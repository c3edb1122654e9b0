"""`python -m pipeline.tools.what_reruns`: which stages `dvc exp run -S ...` would rerun, read only."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from pipeline.tools.what_reruns import changed_parameters, main, rerun_plan


def test_changed_parameters_compares_every_recorded_key_with_the_composed_value():
    lock = {"stages": {
        "a": {"params": {"params.yaml": {"seed": 0, "flow": {"airspeed_ms": 30.0, "mach": 0.1}}}},
        "b": {"params": {"params.yaml": {"flow.mach": 0.1}}},
        "c": {"deps": []}}}
    composed = {"seed": 0, "flow": {"airspeed_ms": 35.0, "mach": 0.1}}
    assert changed_parameters(lock, composed) == {"a": ["flow.airspeed_ms"]}
    changed = changed_parameters(lock, {"seed": 1, "flow": {"mach": 0.2}})
    assert {k: sorted(v) for k, v in changed.items()} == {
        "a": ["flow.airspeed_ms", "flow.mach", "seed"], "b": ["flow.mach"]}   # a removed key differs too


def _project(root):
    """A DVC project without git: stage ``a`` reads ``seed``, ``b`` reads a's output, ``c`` reads the airspeed."""
    from pipeline.config import write_params

    root.mkdir()
    write_params([], root / "params.yaml")
    (root / "dvc.yaml").write_text(
        "stages:\n"
        "  a:\n    cmd: python -c \"open('a.txt', 'w').write('a')\"\n    params: [seed]\n    outs: [a.txt]\n"
        "  b:\n    cmd: python -c \"open('b.txt', 'w').write(open('a.txt').read())\"\n    deps: [a.txt]\n"
        "    outs: [b.txt]\n"
        "  c:\n    cmd: python -c \"open('c.txt', 'w').write('c')\"\n    params: [flow.airspeed_ms]\n"
        "    outs: [c.txt]\n")
    env = {**os.environ, "DVC_NO_ANALYTICS": "1"}
    for command in (["init", "--no-scm", "-q"], ["repro", "-q"]):
        subprocess.run([sys.executable, "-m", "dvc", *command], cwd=root, check=True, capture_output=True, env=env)
    return root


def test_a_parameter_override_reruns_its_stage_and_names_the_key_and_the_rest_downstream(tmp_path, capsys):
    root = _project(tmp_path / "project")
    before = {p.name: p.read_bytes() for p in root.iterdir() if p.is_file()}
    plan = rerun_plan(["seed=7"], root)
    assert plan.changed == {"a": ["parameters seed"]}
    assert plan.downstream == ["b"] and plan.unchanged == ["c"]
    assert {p.name: p.read_bytes() for p in root.iterdir() if p.is_file()} == before   # nothing written
    assert rerun_plan([], root).changed == {}

    assert main(["-S", "flow.airspeed_ms=abc", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "flow.airspeed_ms" in err


@pytest.mark.parametrize("edit, reason", [("code", "changed outs"), ("never", "never ran")])
def test_what_dvc_finds_changed_in_the_workspace_is_a_reason_too(tmp_path, edit, reason):
    root = _project(tmp_path / "project")
    if edit == "code":
        (root / "a.txt").write_text("edited")
    else:
        (root / "dvc.yaml").write_text((root / "dvc.yaml").read_text()
                                       + "  d:\n    cmd: python -c \"open('d.txt', 'w')\"\n    outs: [d.txt]\n")
    plan = rerun_plan([], root)
    stage = "a" if edit == "code" else "d"
    assert any(r.startswith(reason) for r in plan.changed[stage]), plan.changed
