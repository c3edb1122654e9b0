"""Benchmark of the model stages: DLM tables, RFA fit, ASE assembly (three airspeeds), stability analysis.

    python benchmarks/bench_model.py [--repeats 3] [--smoke]

Prints JSON with the median wall time of each step over the repeats (seconds) on the built-in demonstrator.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from pipeline.config import compose_config
from pipeline.io.raw_matrices import RawMatrices
from pipeline.model.assembly import aeroelastic_system_matrix, ase_state_space, fit_aerodynamics, generalised_aero_forces
from pipeline.model.raw_matrices import raw_matrices
from pipeline.model.rfa import default_lag_poles
from pipeline.model.stability import stability_analysis
from pipeline.model.wing import wing_from_config


def one_run(cfg) -> dict[str, float]:
    times = {}
    wing = wing_from_config(cfg.wing)
    t = time.perf_counter()
    raw = RawMatrices(raw_matrices(wing, float(cfg.flow.mach)), {}, "benchmark")
    times["structure_and_dlm_s"] = time.perf_counter() - t
    rfa = cfg.model.rfa
    t = time.perf_counter()
    gaf = generalised_aero_forces(raw, int(rfa.gust_groups))
    k = raw["kred"]
    fit = fit_aerodynamics(gaf, default_lag_poles(k, int(rfa.n_lags)), default_lag_poles(k, int(rfa.gust_n_lags)),
                           float(rfa.gust_delay_tolerance))
    times["gaf_and_rfa_fit_s"] = time.perf_counter() - t
    t = time.perf_counter()
    for U in cfg.flow.airspeeds_ms:
        ase_state_space(raw, fit, float(U), float(cfg.flow.air_density_kgm3), 0.011, float(cfg.model.dt_s))
    times["assembly_3_airspeeds_s"] = time.perf_counter() - t
    t = time.perf_counter()
    st = cfg.model.stability
    speeds = np.arange(st.airspeed_min_ms, st.airspeed_max_ms + 0.5 * st.airspeed_step_ms, st.airspeed_step_ms)
    stability_analysis(lambda U: aeroelastic_system_matrix(raw, fit, U, float(cfg.flow.air_density_kgm3)), speeds,
                       np.sqrt(np.diag(raw["Kff"])))
    times["stability_analysis_s"] = time.perf_counter() - t
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it): the tiny profile's coarse wing")
    args = parser.parse_args()
    if args.smoke:
        args.repeats = 1
    cfg = compose_config(["+profile=ci"] if args.smoke else [])
    runs = [one_run(cfg) for _ in range(args.repeats)]
    result = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
    result.update({"repeats": args.repeats, "n_panels": int(cfg.wing.aero.spanwise_panels * cfg.wing.aero.chordwise_panels),
                   "n_reduced_frequencies": len(cfg.wing.aero.reduced_frequencies)})
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
