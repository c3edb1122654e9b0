"""The deployment-gate quantities of a scaled static gain on the verification plant (prints JSON lines).

    python benchmarks/static_gain_gates.py 1.0 0.5 0.3 0.2 0.15 0.12 0.1
    python benchmarks/static_gain_gates.py --smoke      (factor 0.2, the tiny profile after its dvc repro; CI)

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

from pipeline.config import scenario_settings
from pipeline.control.gates import gate_quantities
from static_gain_setup import nominal_static_gain_setup

KEYS = ("wrbm_reduction_pct_8p6hz_1gen", "wrbm_reduction_pct_8p6hz_2gen", "gain_margin_db_30ms", "gain_margin_db_40ms",
        "gain_margin_db_50ms", "phase_margin_deg_30ms", "phase_margin_deg_40ms", "phase_margin_deg_50ms",
        "calm_air_flap_std_deg_nonlinear", "one_minus_cos_attenuation_db_max", "rate_limit_wrbm_increase_pct",
        "sequential_max_switch_overshoot_pct", "chirp_max_attenuation_db_30ms", "chirp_max_amplification_db_30ms",
        "chirp_max_amplification_db_40ms", "chirp_max_amplification_db_50ms")


def main() -> None:
    smoke = "--smoke" in sys.argv[1:]
    factors = [float(c) for c in sys.argv[1:] if c != "--smoke"] or ([0.2] if smoke else [1.0])
    threadpool_limits(1)
    setup = nominal_static_gain_setup(["+profile=ci"] if smoke else [])
    for c in factors:
        q = gate_quantities(setup.scaled(c), setup.models, setup.plant, set_name="flap4", **scenario_settings(setup.cfg))
        print(json.dumps({"factor": c, "gain": (c * setup.gain.gain).tolist()[0], **{k: q[k] for k in KEYS}}),
              flush=True)


if __name__ == "__main__":
    main()
