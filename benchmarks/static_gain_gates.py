"""The deployment-gate quantities of a scaled static gain on the verification plant (prints JSON lines).

    python benchmarks/static_gain_gates.py 1.0 0.5 0.3 0.2 0.15 0.12 0.1

The H2-optimal static output feedback of the reward objective (the ``static_gain`` baseline ``nominal``, designed
at 30/40/50 m/s for flap4) times each factor ``c``, through :func:`pipeline.control.gates.gate_quantities` on the
verify stage's plant (identified actuators, sensor delay and noise): the reference for what a linearised policy
of a given loop gain can show in every gate, on the nonlinear plant (``benchmarks/static_gain_front.py`` is the
margin-constrained optimum on the linear models).
"""

from __future__ import annotations

import json
import sys

from threadpoolctl import threadpool_limits

from pipeline.config import REPO_ROOT, compose_config
from pipeline.control.baselines.design import design_static_gains, settings_from_config
from pipeline.control.gates import gate_quantities
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.model.responses import reference_frequency
from pipeline.sim.controllers import StaticGainController
from pipeline.sim.implementation import verification_plant

KEYS = ("wrbm_reduction_pct_8p6hz_1gen", "wrbm_reduction_pct_8p6hz_2gen", "gain_margin_db_30ms", "gain_margin_db_40ms",
        "gain_margin_db_50ms", "phase_margin_deg_30ms", "phase_margin_deg_40ms", "phase_margin_deg_50ms",
        "calm_air_flap_std_deg_nonlinear", "one_minus_cos_attenuation_db_max", "rate_limit_wrbm_increase_pct",
        "sequential_max_switch_overshoot_pct", "chirp_max_attenuation_db_30ms", "chirp_max_amplification_db_30ms",
        "chirp_max_amplification_db_40ms", "chirp_max_amplification_db_50ms")


def main() -> None:
    factors = [float(c) for c in sys.argv[1:]] or [1.0]
    threadpool_limits(1)
    cfg = compose_config(["baselines.static_gain.variants={nominal: {design_airspeeds_ms: [30.0, 40.0, 50.0], "
                          "input_gain_factors: [1.0]}}"])
    models = {float(u): load_ase_model(model_path(REPO_ROOT / cfg.paths.models, float(u)))
              for u in cfg.flow.airspeeds_ms}
    plant = verification_plant(cfg, REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file))
    nominal = float(cfg.flow.airspeed_ms)
    reference_hz = reference_frequency(models[nominal], cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)
    settings = settings_from_config(cfg.baselines, cfg.gust, nominal, reference_hz)
    design = next(b for b in design_static_gains(settings, models) if b.actuator_set == "flap4")
    K = design.controller
    for c in factors:
        scaled = StaticGainController(c * K.gain, K.observation_names, K.command_names, K.dt, K.command_limit)
        q = gate_quantities(scaled, models, plant, cfg, "flap4")
        print(json.dumps({"factor": c, "gain": (c * K.gain).tolist()[0], **{k: q[k] for k in KEYS}}), flush=True)


if __name__ == "__main__":
    main()
