"""The whole model chain against a published benchmark: the Goland wing's modes and flutter point."""

import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.config import CONF_DIR, compose_config
from pipeline.io.raw_matrices import RawMatrices
from pipeline.model.assembly import fit_aerodynamics, generalised_aero_forces
from pipeline.model.flutter import analyse_stability, main as flutter_main
from pipeline.model.raw_matrices import raw_matrices
from pipeline.model.rfa import default_lag_poles
from pipeline.model.wing import wing_from_config

GOLAND = dict(span=6.096, EI=9.77e6, GJ=0.987e6, m=35.71, I_ea=8.64)


@pytest.fixture(scope="module")
def goland():
    wing = wing_from_config(OmegaConf.load(CONF_DIR / "wing" / "goland.yaml"))
    flow = OmegaConf.load(CONF_DIR / "flow" / "goland.yaml")
    raw = RawMatrices(raw_matrices(wing, float(flow.mach)), {}, "goland")
    return wing, flow, raw


def test_uncoupled_goland_beam_has_the_analytic_bending_and_torsion_frequencies():
    """With the centre of gravity on the elastic axis, bending and torsion decouple: the clamped-beam values."""
    cfg = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "wing" / "goland.yaml"))
    cfg["stations"]["centre_of_gravity"] = cfg["stations"]["elastic_axis"]
    raw = raw_matrices(wing_from_config(cfg), 0.0)
    omega = np.sqrt(np.diag(raw["Kff"]))
    L = GOLAND["span"]
    bending = 1.8751**2 * np.sqrt(GOLAND["EI"] / (GOLAND["m"] * L**4))       # 49.5 rad/s
    torsion = 0.5 * np.pi * np.sqrt(GOLAND["GJ"] / (GOLAND["I_ea"] * L**2))  # 87.1 rad/s
    assert bending == pytest.approx(49.5, abs=0.05) and torsion == pytest.approx(87.1, abs=0.05)
    assert omega[0] == pytest.approx(bending, rel=0.003)
    assert omega[1] == pytest.approx(torsion, rel=0.003)


def test_goland_coupled_frequencies(goland):
    """The c.g. offset couples the modes: the first drops below the uncoupled 49.5 rad/s, the second rises above
    87.1 rad/s (the values quoted in conf/wing/goland.yaml)."""
    _, _, raw = goland
    omega = np.sqrt(np.diag(raw["Kff"]))
    assert omega[0] < 49.5 and omega[1] > 87.1
    assert omega[:3] == pytest.approx([48.2, 95.7, 244.1], abs=0.15)


def test_goland_flutter_speed_and_frequency_with_three_dimensional_aerodynamics(goland):
    """Published 3-D values: ~164-166 m/s at ~69-70 rad/s (rho = 1.02 kg/m^3); ours 166.6 m/s, 70.0 rad/s."""
    wing, flow, raw = goland
    gaf = generalised_aero_forces(raw, 4)
    k = raw["kred"]
    fit = fit_aerodynamics(gaf, default_lag_poles(k, 4), default_lag_poles(k, 4))
    result = analyse_stability(raw, fit, float(flow.air_density_kgm3),
                               {"airspeed_min_ms": 50.0, "airspeed_max_ms": 200.0, "airspeed_step_ms": 2.0})
    assert result.flutter_status == "found"
    assert result.flutter_speed == pytest.approx(165.0, rel=0.02)
    assert 2 * np.pi * result.flutter_frequency_hz == pytest.approx(69.5, rel=0.02)
    assert result.flutter_mode == 1  # the torsion branch goes unstable
    assert result.divergence_status == "none_in_range"


def test_flutter_entry_point_runs_any_wing_config_and_writes_only_what_it_is_asked(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "goland.json"
    assert flutter_main(["wing=goland", "flow=goland", "model.rfa.n_lags=4", "model.stability.airspeed_step_ms=5",
                         "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "flutter at 16" in printed and "rho = 1.02" in printed
    verdict = OmegaConf.to_container(OmegaConf.load(out))
    assert verdict["flutter_status"] == "found" and verdict["flutter_mode"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["goland.json"]


def test_each_wing_has_its_own_stability_sweep():
    assert compose_config().model.stability.airspeed_max_ms == 80.0
    goland = compose_config(["wing=goland", "flow=goland"]).model.stability
    assert (goland.airspeed_min_ms, goland.airspeed_max_ms) == (50.0, 200.0)
