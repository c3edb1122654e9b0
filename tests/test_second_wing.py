"""A second wing through the whole tiny-profile pipeline: the Goland wing (first bending 7.9 Hz, 120 m/s).

In a copy of the checkout (like `.ci/run pipeline`), `python -m pipeline.config compose +profile=ci wing=goland
flow=goland wing.structure.modal_damping=0.01` and every stage of `dvc.yaml` in dependency order (the stage
commands themselves; DVC's bookkeeping is the CI job's business). The metrics must carry the wing's own reference frequency and the report must show it.
Several minutes on two cores: marked slow. Two overrides make the benchmark wing a GLA plant: 1 % modal damping
(the benchmark has none; its in-plane bending modes, without aerodynamic damping either, are then undamped and the
baselines' balanced reduction, which needs a Hurwitz plant, refuses the model), and two gust panel groups (its
unswept leading edge puts a whole row of control points at the first x: with the tiny profile's four chordwise
panels, four groups leave the first one without penetration delay, which assemble refuses). A third states the
RFA bound honestly: the tiny profile's coarse Goland table with 4 lags fits with 9.9 % (flap columns at k = 2),
above the profile's 8 %, so model.rfa.max_rel_error is 0.12 here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.io import metric_keys as keys

ROOT = Path(__file__).resolve().parents[1]
GOLAND = ["+profile=ci", "wing=goland", "flow=goland", "wing.structure.modal_damping=0.01", "model.rfa.gust_groups=2",
          "model.rfa.max_rel_error=0.12"]


def stage_commands(dvc_yaml: Path) -> list[tuple[str, str]]:
    """``(stage name, cmd)`` of every stage (``foreach`` expanded) in an order where each runs after the stages
    whose outputs it depends on."""
    doc = yaml.safe_load(dvc_yaml.read_text())["stages"]
    stages = {}
    for name, stage in doc.items():
        if "foreach" in stage:
            for item in stage["foreach"]:
                text = yaml.safe_dump(stage["do"]).replace("${item}", str(item))
                stages[f"{name}@{item}"] = yaml.safe_load(text)
        else:
            stages[name] = stage

    def outs(stage):
        return [e if isinstance(e, str) else next(iter(e)) for key in ("outs", "metrics", "plots")
                for e in stage.get(key, [])]

    def needs(stage, other) -> bool:
        return any(d == o or d.startswith(o + "/") or o.startswith(d + "/")
                   for d in stage.get("deps", []) for o in outs(other))

    order: list[str] = []
    while len(order) < len(stages):
        ready = [n for n, s in stages.items() if n not in order
                 and not any(needs(s, stages[m]) for m in stages if m != n and m not in order)]
        if not ready:
            raise AssertionError(f"dependency cycle among {sorted(set(stages) - set(order))}")
        order += ready
    return [(n, stages[n]["cmd"]) for n in order]


def copy_checkout(target: Path) -> None:
    """The tracked and untracked-not-ignored files of the checkout (the working tree as it is), no outputs."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           capture_output=True, check=True).stdout.split(b"\0")
    for name in filter(None, files):
        rel = Path(name.decode())
        if rel.parts[0] in ("data", "plots", "metrics") or not (ROOT / rel).is_file():
            continue
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        (target / rel).write_bytes((ROOT / rel).read_bytes())


def test_a_gust_group_without_penetration_delay_is_refused_naming_the_key(tmp_path):
    """The Goland wing's unswept leading edge: with four groups over four chordwise panels the first group is the
    first row of control points alone (delay 0, a state without dynamics); two groups each have a delay."""
    from pipeline.config import compose_config
    from pipeline.io.errors import ConfigError
    from pipeline.io.raw_matrices import load_raw_matrices
    from pipeline.model.assembly import ase_state_space, fit_aerodynamics, generalised_aero_forces
    from pipeline.model.demonstrator import build_raw_matrices
    from pipeline.model.rfa import default_lag_poles

    cfg = compose_config(GOLAND[:3] + [f"paths.demonstrator_matrices={tmp_path}/m.mat",
                                       f"paths.metrics={tmp_path}/metrics"])
    raw = load_raw_matrices(build_raw_matrices(cfg))
    poles = default_lag_poles(raw["kred"], 2)

    def model(groups: int):
        fit = fit_aerodynamics(generalised_aero_forces(raw, groups), poles, poles, 0.03)
        return ase_state_space(raw, fit, 120.0, 1.02, 0.011, 1e-3)

    with pytest.raises(ConfigError, match="model.rfa.gust_groups"):
        model(4)
    assert not np.any(np.all(model(2).A == 0.0, axis=1))    # every state has dynamics


def test_stage_order_follows_the_dependencies():
    order = [name for name, _ in stage_commands(ROOT / "dvc.yaml")]
    assert order.index("assemble") < order.index("train@flap4") < order.index("verify") < order.index("report")
    assert order.index("identify") < order.index("compare") and order.index("windtunnel") < order.index("compare")


@pytest.mark.slow
def test_the_goland_wing_runs_the_tiny_pipeline_with_its_own_reference_frequency(tmp_path):
    copy = tmp_path / "checkout"
    copy_checkout(copy)
    env = {**os.environ, "PYTHONPATH": str(copy), "MLFLOW_DISABLE_TELEMETRY": "true"}

    def run(args: list[str]) -> None:
        done = subprocess.run([sys.executable, *args], cwd=copy, env=env, capture_output=True, text=True)
        assert done.returncode == 0, f"{' '.join(args)}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"

    run(["-m", "pipeline.config", "compose", *GOLAND])
    for _, cmd in stage_commands(copy / "dvc.yaml"):
        assert cmd.startswith("python ")
        run(cmd.split()[1:])
    run(["-m", "pipeline.report.check"])

    # the full summaries (metrics/<file> holds only the headline keys, issue 21)
    metrics = {p.name: json.loads(p.read_text()) for p in (copy / "metrics" / "summaries").glob("*.json")}
    model = metrics["model.json"]
    f_ref = model["reference_frequency_hz"]
    assert f_ref == pytest.approx(round(model["first_bending_hz"], 1)) and abs(f_ref - 8.6) > 0.3
    for file in ("train_flap4.json", "verify.json", "compare.json", "controllers.json", "baselines.json"):
        assert metrics[file]["reference_frequency_hz"] == f_ref, file
    assert keys.wrbm_p2p("open", f_ref, 1) in model
    assert keys.wrbm_reduction(f_ref) in metrics["train_flap4.json"]
    assert keys.wrbm_reduction(f_ref, 1) in metrics["verify.json"]
    assert keys.wrbm_reduction(f_ref, 2, source="exp") in metrics["compare.json"]
    assert keys.per_airspeed("gain_margin_db", 120.0) in metrics["verify.json"]
    flap4 = metrics["controllers.json"]["controllers"]["flap4"]
    assert keys.wrbm_reduction(f_ref, 1, source="tunnel") in flap4
    html = (copy / "data" / "report" / "report.html").read_text()
    assert f"harmonic gust {f_ref:g} Hz" in html and "8.6 Hz, one generator" not in html
