"""The policy the pipeline certified at d2ea79d limit-cycles on the deployed loop; the verification must see it.

``tests/data/limit_cycling_flap4``: its exported actor and the identified actuators of that run. The wing is the
built-in demonstrator, built here from ``conf/wing`` (the same code as the ``demonstrator`` and ``assemble``
stages, two airspeeds). What must hold (issue 20):

- the linear implementation loop is unstable at 40 and 50 m/s, and its least stable pole sits within 1 Hz of the
  limit cycle the nonlinear calm-air run shows;
- the training model's loop, which the old verification analysed, calls the same policy stable (so the test is
  about the loop analysed, not about the policy);
- the deployment gates of the default recipe reject it, naming the implementation-loop margins and the
  limit-cycle probes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.config import compose_config, training_settings
from pipeline.control.gates import gate_quantities
from pipeline.control.training import selection_settings
from pipeline.io.ase_model import FLAP_NAMES
from pipeline.model.assemble import sensor_filter_from_config
from pipeline.model.assembly import ase_state_space, fit_aerodynamics, generalised_aero_forces
from pipeline.model.inputs import lag_poles_from_config
from pipeline.model.raw_matrices import raw_matrices
from pipeline.model.rfa import default_lag_poles
from pipeline.model.wing import wing_from_config
from pipeline.io.raw_matrices import load_raw_matrices, save_raw_matrices
from pipeline.sim import stability
from pipeline.sim.identified_file import read_identified_params
from pipeline.sim.controllers import load_controller
from pipeline.sim.implementation import ImplementationPlant
from pipeline.sim.response import oscillation_statistics

DATA = Path(__file__).parent / "data" / "limit_cycling_flap4"


@pytest.fixture(scope="module")
def setting(tmp_path_factory):
    cfg = compose_config()
    path = tmp_path_factory.mktemp("demonstrator") / "matrices.mat"
    save_raw_matrices(raw_matrices(wing_from_config(cfg.wing), float(cfg.flow.mach)), path, {"wing": "demonstrator"})
    raw = load_raw_matrices(path)
    rfa = cfg.model.rfa
    gaf = generalised_aero_forces(raw, int(rfa.gust_groups))
    fit = fit_aerodynamics(gaf, lag_poles_from_config(rfa, raw["kred"]),
                           default_lag_poles(raw["kred"], int(rfa.gust_n_lags)), float(rfa.gust_delay_tolerance))
    models = {u: ase_state_space(raw, fit, u, float(cfg.flow.air_density_kgm3),
                                 float(cfg.model.actuator_time_constant_s), float(cfg.model.dt_s),
                                 sensor_filter_from_config(cfg.model))
              for u in (30.0, 35.0, 40.0, 45.0, 50.0)}
    policy = load_controller(DATA / "actor_numpy.npz")
    actuators = read_identified_params(DATA / "identified.json", FLAP_NAMES)
    plant = ImplementationPlant(actuators=actuators, sensor_delay_s=float(cfg.actuators.sensor_delay_s),
                                sensor_noise_ms2=float(cfg.actuators.sensor_noise_ms2), seed=7)
    return cfg, models, policy, plant


def _jacobian(policy):
    steps = np.array([1e-3 if n.startswith("acc_") else 1e-5 for n in policy.observation_names])
    return stability.policy_jacobian(policy, steps)[0]


@pytest.mark.parametrize("airspeed", [40.0, 50.0])
def test_unstable_on_the_implementation_loop_and_the_pole_predicts_the_limit_cycle(setting, airspeed):
    cfg, models, policy, plant = setting
    model = models[airspeed]
    K = _jacobian(policy)
    freqs = np.geomspace(0.05, 500.0, 4000)
    deployed = stability.analyse_loop(plant.loop_model(model), policy.observation_names, policy.command_names, K,
                                      freqs)
    trained = stability.analyse_loop(model, policy.observation_names, policy.command_names, K, freqs)
    assert trained.stable and trained.phase_margin_deg > 30.0        # what the old verification certified
    assert not deployed.stable and deployed.spectral_radius > 1.05
    assert deployed.gain_margin_db is None and deployed.phase_margin_deg is None   # no margin for an unstable loop
    calm = plant.simulate(model, policy, np.zeros((1, 20001)), outputs=("flap4",)).output("flap4")[0, 10000:]
    cycle = oscillation_statistics(calm, model.dt, 2.0 * 8.6)
    assert np.degrees(cycle.std) > 1.0                                  # issue 20: 2.27 / 2.59 deg at 40 / 50 m/s
    assert abs(cycle.dominant_frequency_hz - deployed.largest_pole_frequency_hz) < 1.0


def test_the_default_gates_reject_it(setting):
    cfg, models, policy, plant = setting
    settings = training_settings(cfg)
    gates = selection_settings(settings.train, settings.flow).gates
    quantities = gate_quantities(policy, models, plant, settings.flow, settings.gust, settings.verify, "flap4")
    missed = gates.check(quantities)
    assert any(m.startswith("phase_margin_deg_min: phase_margin_deg_40ms = nan") for m in missed), missed
    assert any(m.startswith("limit_cycle_flap_std_deg_max") for m in missed), missed
    assert any(m.startswith("limit_cycle_hf_flap_rms_deg_max") for m in missed), missed
    assert quantities["limit_cycle_flap_std_deg_calm_40ms"] > 1.0
    assert quantities["limit_cycle_flap_std_deg_calm_30ms"] < 0.3      # quiet at 30 m/s in calm air ...
    assert quantities["limit_cycle_flap_std_deg_chirp_tail"] > 1.0     # ... but not after the chirp
