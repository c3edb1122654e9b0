"""Report stage: render on small synthetic inputs and check the HTML really contains every figure and number."""

from __future__ import annotations

import base64
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from omegaconf import OmegaConf

from pipeline.config import compose_config, load_params
from pipeline.io.errors import InputError
from pipeline.report.check import parse_report, report_problems
from pipeline.io.metric_keys import KeyContext
from pipeline.report.controller_table import table_columns
from pipeline.report.headline import lookup
from pipeline.report.report import build_report

DVC_YAML = """
stages:
  assemble:
    cmd: python -m pipeline.model.assemble
    metrics:
      - metrics/model.json:
          cache: false
  rig:
    cmd: python -m pipeline.actuators.rig
  train:
    foreach: [flap4, flaps34]
    do:
      cmd: python -m pipeline.control.train ${item}
      metrics:
        - metrics/train_${item}.json:
            cache: false
"""


def tiny_png(path: Path, value: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(1, 1), dpi=20)
    ax.plot([0, 1], [0, value])
    fig.savefig(path)
    plt.close(fig)


def write_json(path: Path, payload) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload))


@pytest.fixture
def project(tmp_path):
    """A synthetic project tree: figures of every required section, metrics, a history and a spectrum file."""
    root = tmp_path
    figures = ["model/fig1_model_overview.png", "model/rfa_fit.png", "identify/flap4.png",
               "train/flap4/training_statistics.png", "train/flaps34/wrbm_attenuation.png",
               "verify/fig10_airspeed_attenuation.png", "compare/fig12_sweep_1gen.png"]
    for i, name in enumerate(figures):
        tiny_png(root / "plots" / name, float(i))
    write_json(root / "metrics/model.json", {"n_states": 255, "first_bending_hz": 8.61, "reference_frequency_hz": 8.6,
                                             "wrbm_p2p_open_nm_8p6hz_1gen": 167.1})
    write_json(root / "metrics/timings/assemble.json", {"stage_wall_s": 12.5, "parts_s": {"rfa_s": 1.0}})
    write_json(root / "metrics/actuators.json", {"source": "synthetic"})
    write_json(root / "metrics/train_flap4.json", {"wrbm_reduction_pct_8p6hz": 61.0})
    write_json(root / "metrics/timings/train_flap4.json", {"stage_wall_s": 600.0, "train_wall_s": 590.0})
    write_json(root / "metrics/verify.json", {"chirp_max_attenuation_db_30ms": 17.2})
    write_json(root / "metrics/compare.json", {"exp_wrbm_reduction_pct_8p6hz_1gen": 63.5})
    history = [{"episode": k + 1, "env_steps": 1000 * (k + 1), "reward": 10.0 + k, "reward_moving_average": 10.0,
                "q0": 1.0, "wrbm_p2p": 100.0 - k, "acc_5a_p2p": 5.0, "airspeed": 30.0} for k in range(3)]
    other = [{**h, "reward_moving_average": 14.0} for h in history[:2]]      # a second seed, a shorter curve
    write_json(root / "data/policies/flap4/training_history.json",
               {"checkpoints": [], "episodes": history, "exported_seed": 0,
                "per_seed": [{"seed": 0, "episodes": history}, {"seed": 1, "episodes": other}]})
    spectra = xr.Dataset({"wrbm_attenuation": (("airspeed", "frequency"), np.array([[-1.0, -18.0], [0.5, 7.0]]))},
                         coords={"airspeed": [30.0, 50.0], "frequency": [1.0, 8.6]})
    (root / "data/verify").mkdir(parents=True)
    spectra.to_netcdf(root / "data/verify/airspeed_spectra.nc")
    (root / "dvc.yaml").write_text(DVC_YAML)
    (root / "params.yaml").write_text(OmegaConf.to_yaml(compose_config()))   # not the working params.yaml
    return root, figures


def render(root: Path):
    cfg = load_params(root / "params.yaml")
    summary = build_report(cfg, root, root / "params.yaml")
    return cfg, summary, parse_report((root / cfg.report.output).read_text())


def test_every_figure_is_embedded_byte_for_byte(project):
    root, figures = project
    _, _, parser = render(root)
    assert sorted(parser.images) == sorted(figures)
    for name, src in parser.images.items():
        prefix = "data:image/png;base64,"
        assert src.startswith(prefix)
        assert base64.b64decode(src[len(prefix):]) == (root / "plots" / name).read_bytes()


def test_report_check_finds_unembedded_figures_and_missing_sections(project):
    root, _ = project
    cfg, _, _ = render(root)
    html_text = (root / cfg.report.output).read_text()
    assert report_problems(html_text, root / "plots") == ["section 'baselines' reports missing inputs",
                                                          "section 'controllers' reports missing inputs"]
    tiny_png(root / "plots/verify/late_figure.png", 9.0)                # written after the report
    assert "not embedded: plots/verify/late_figure.png" in report_problems(html_text, root / "plots")


def test_headline_table_and_missing_parts(project):
    root, _ = project
    _, _, parser = render(root)
    headline = parser.section_text["headline"]
    assert "167.1 N m" in headline and "165–170 N m" in headline          # this run next to the paper
    assert "63.5 %" in headline and "65 %" in headline
    assert "within" in headline                                          # 167.1 inside 165-170
    assert "missing" in headline                                         # e.g. the two-generator values
    assert "Missing" in parser.section_text["baselines"]                 # optional section without inputs
    assert "Missing" not in parser.section_text["model"]
    assert "first_bending_hz" in parser.section_text["model"]           # the model summary table
    assert "seed: 0" in parser.section_text["config"]                   # the composed params.yaml
    assert "torch" in parser.section_text["config"]                     # package versions


def test_pipeline_timings_read_only_recorded_wall_times(project):
    root, _ = project
    _, summary, parser = render(root)
    written = json.loads((root / "metrics/timings/pipeline.json").read_text())
    assert written["stage_wall_s"] == {"assemble": 12.5, "rig": None, "train@flap4": 600.0, "train@flaps34": None}
    assert written["stages_without_wall_time"] == ["rig", "train@flaps34"]
    assert written["recorded_wall_s_total"] == pytest.approx(612.5)
    assert written["stage_wall_s_source"]["train@flap4"]["source"] == "metrics/timings/train_flap4.json:stage_wall_s"
    assert {k: summary[k] for k in written} == written
    results = json.loads((root / "metrics/summaries/pipeline.json").read_text())  # findings only (the DVC metric: counts)
    assert not [key for key in results if "wall" in key] and "findings_agree" in results
    own = json.loads((root / "metrics/timings/report.json").read_text())  # the runner's file of the report stage
    assert own["stage"] == "report" and own["stage_wall_s"] > 0
    assert "0.1639 h" in parser.section_text["headline"]                  # training time: 590 s from the timings


def test_plot_data_for_dvc_plots(project):
    root, _ = project
    cfg, _, _ = render(root)
    out = root / cfg.report.plot_data_dir
    training = list(csv.DictReader(io.StringIO((out / "training_flap4.csv").read_text())))
    assert [float(r["reward"]) for r in training] == [10.0, 11.0, 12.0]
    assert [r["reward_moving_average_seed_median"] for r in training] == ["12.0", "12.0", ""]   # over both seeds
    assert [r["reward_moving_average_seed_high"] for r in training][:2] == ["14.0", "14.0"]
    assert not (out / "training_flaps34.csv").exists()                  # no history, no table
    spectra = list(csv.DictReader(io.StringIO((out / "attenuation_airspeeds.csv").read_text())))
    assert [float(r["attenuation_db_50ms"]) for r in spectra] == [0.5, 7.0]
    assert [float(r["frequency_hz"]) for r in spectra] == [1.0, 8.6]


def test_required_section_missing_stops_before_writing(project):
    root, _ = project
    for png in (root / "plots/verify").glob("*.png"):
        png.unlink()
    (root / "metrics/verify.json").unlink()
    cfg = load_params(root / "params.yaml")
    with pytest.raises(InputError, match="verify"):
        build_report(cfg, root, root / "params.yaml")
    assert not (root / cfg.report.output).exists()
    assert not (root / "metrics/timings/pipeline.json").exists()
    assert not list(root.rglob(".gla-staging"))


def test_a_broken_figure_is_refused(project):
    root, _ = project
    (root / "plots/model/rfa_fit.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="PNG"):
        build_report(load_params(root / "params.yaml"), root, root / "params.yaml")


def test_lookup_follows_dicts_and_list_indices():
    metrics = {"b.json": {"controllers": {"lqg": {"linear": [{"x": 66.0}, {"x": 40.0}]}}, "flag": True,
                          "nan": float("nan")}}
    assert lookup(metrics, "b.json:controllers.lqg.linear.1.x") == 40.0
    assert lookup(metrics, "b.json:controllers.lqg.linear.2.x") is None
    assert lookup(metrics, "b.json:flag") is None and lookup(metrics, "b.json:nan") is None
    assert lookup(metrics, "other.json:x") is None
    with pytest.raises(InputError):
        lookup(metrics, "no-colon")


def controllers_metrics(cfg) -> dict:
    """A ``metrics/controllers.json`` with every key the configured table shows, for two controllers."""
    context = KeyContext(reference_hz=8.6, airspeeds_ms=(30.0, 40.0, 50.0), design_airspeed_ms=30.0)
    keys = {k for c in table_columns(cfg.report.controller_table, context) for k in c.keys}
    entry = {k: 1.5 for k in keys} | {"kind": "sac", "family": "sac", "actuator_set": "flap4",
                                      "design_effort": "SAC training loop", "closed_loop_stable_30ms": True,
                                      "gain_margin_db_50ms": None,
                                      "design_source": "metrics/timings/train_flap4.json:train_wall_s"}
    static = entry | {"kind": "baseline", "family": "static_gain", "design_effort": "synthesis",
                      "design_source": "metrics/timings/baselines.json:controllers.static_flap4.design_wall_time_s"}
    return {"controllers": {"static_flap4": static, "flap4": entry},
            "controller_order": ["flap4", "static_flap4"],
            "figures": ["controllers/chirp_attenuation_30ms.png", "controllers/tunnel_sweep.png"]}


def test_controller_table_has_a_row_per_controller_and_the_check_sees_gaps(project):
    root, _ = project
    cfg = load_params(root / "params.yaml")
    payload = controllers_metrics(cfg)
    write_json(root / "metrics/controllers.json", payload)
    write_json(root / "metrics/timings/baselines.json", {"controllers": {"static_flap4": {"design_wall_time_s": 0.25}}})
    for figure in payload["figures"]:
        tiny_png(root / "plots" / figure, 1.0)
    _, _, parser = render(root)
    assert list(parser.controller_rows) == ["flap4", "static_flap4"]          # controller_order, SAC first
    flap4 = parser.controller_rows["flap4"]
    assert flap4[:4] == ["flap4", "sac", "sac", "flap4"]
    assert "590" in flap4 and "0.25" in parser.controller_rows["static_flap4"]  # design effort from the timings
    assert "yes / 1.5 / 1.5" in flap4                                          # stable 30 / 40 / 50 m/s
    assert "1.5 / 1.5 / none" in flap4                                         # a margin without a crossing
    html_text = (root / cfg.report.output).read_text()
    check = lambda: report_problems(html_text, root / "plots", root / "metrics")  # noqa: E731
    assert check() == ["section 'baselines' reports missing inputs"]

    (root / "plots/controllers/tunnel_sweep.png").unlink()
    assert "missing figure: plots/controllers/tunnel_sweep.png (listed in metrics/controllers.json)" in check()
    payload["controllers"]["lqg_flap4"] = payload["controllers"]["flap4"]     # a controller the table lacks
    write_json(root / "metrics/controllers.json", payload)
    assert "controller table has no row for 'lqg_flap4' (metrics/controllers.json)" in check()


def test_controller_table_cells_of_absent_keys_are_missing_and_flagged(project):
    root, _ = project
    cfg = load_params(root / "params.yaml")
    payload = controllers_metrics(cfg)
    del payload["controllers"]["static_flap4"]["tunnel_wrbm_reduction_pct_8p6hz_2gen"]
    write_json(root / "metrics/controllers.json", payload)
    write_json(root / "metrics/timings/baselines.json", {"controllers": {"static_flap4": {"design_wall_time_s": 0.25}}})
    for figure in payload["figures"]:
        tiny_png(root / "plots" / figure, 1.0)
    _, _, parser = render(root)
    assert "1.5 / missing" in parser.controller_rows["static_flap4"]
    html_text = (root / cfg.report.output).read_text()
    assert "controller table row 'static_flap4' has missing values" in report_problems(
        html_text, root / "plots", root / "metrics")
    # and a report rendered without the table fails the check when the comparison exists
    no_table = html_text.replace('id="controller-table"', 'id="other"')
    assert ("no controller table (id controller-table) although metrics/controllers.json exists"
            in report_problems(no_table, root / "plots", root / "metrics"))


def test_a_training_curve_of_one_point_is_refused_with_the_file_named(tmp_path):
    from pipeline.io.errors import InputError
    from pipeline.report.plot_data import training_curve_csv

    path = tmp_path / "training_history.json"
    point = {"episode": 1, "env_steps": 10, "reward": 1.0, "reward_moving_average": 1.0, "q0": 0.0,
             "wrbm_p2p": 1.0, "acc_5a_p2p": 1.0}
    write_json(path, {"episodes": [point]})
    with pytest.raises(InputError, match="training_history.json.*at least 2 points"):
        training_curve_csv(path)
