"""The reduction-margin front of a static policy on the linear models: what a linearised SAC policy can reach.

Near the trim point a SAC actor is a static map, and its linearised loop is that of its Jacobian ``K`` (a static
gain from the observations to the flap command, :func:`pipeline.sim.stability.policy_jacobian`). So the best any
static gain can do -- the largest harmonic WRBM reduction at the reference frequency for given gain and phase
margins at every airspeed -- bounds what the linearised policy can show in the margins gates. This script
maximises the reduction at 30 m/s over the gains ``K`` (n_obs values) subject to GM >= g and PM >= p at
30/40/50 m/s and closed-loop stability, for a few (g, p) pairs, and prints JSON.

Usage: ``python benchmarks/static_gain_front.py [--models data/models] [--starts 12] [--smoke]`` (``--smoke``: one
start of a few iterations for one margin pair, what CI runs)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from pipeline.io.ase_model import load_ase_model
from pipeline.sim.stability import (closed_loop_matrix, input_loop_transfer, plant_responses, spectral_radius,
                                    stability_margins)

OBSERVATIONS = ("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")
COMMANDS = ("flap4_cmd",)
SCALE = np.array([10.0, 10.0, 10.0, 10.0, np.radians(10.0)])  # the training task's observation scales


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--reference-hz", type=float, default=8.6)
    parser.add_argument("--starts", type=int, default=12)
    parser.add_argument("--smoke", action="store_true", help="a seconds-long run that only proves the script works (CI runs it)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.starts = 1
    pairs = ((6.0, 45.0),) if args.smoke else ((6.0, 45.0), (6.0, 30.0), (6.0, 20.0), (3.0, 15.0))
    max_iter = 20 if args.smoke else 400
    models = [load_ase_model(Path(args.models) / f"ase_{u}ms.nc") for u in (30, 40, 50)]
    margin_f = np.geomspace(0.05, 499.0, 200 if args.smoke else 1500)
    grids = [np.unique(np.r_[margin_f, args.reference_hz]) for _ in models]
    plants = [plant_responses(m, OBSERVATIONS, COMMANDS, ("Mx",), f) for m, f in zip(models, grids)]
    i_ref = int(np.argmin(np.abs(grids[0] - args.reference_hz)))

    def evaluate(k_normalised: np.ndarray, check_stability: bool = True) -> dict:
        K = (k_normalised * np.radians(10.0) / SCALE)[None, :]      # rad per observation unit
        out = {}
        for u, m, p in zip((30, 40, 50), models, plants):
            Kf = np.broadcast_to(K, (len(p.freqs_hz),) + K.shape)
            L = input_loop_transfer(p.yu, Kf, 0)
            mg = stability_margins(p.freqs_hz, L)
            closed = p.ew[:, 0, 0] + (p.eu @ K @ np.linalg.solve(np.eye(5)[None] - p.yu @ K, p.yw))[:, 0, 0]
            out[u] = {"gm": mg.gain_margin_db, "pm": mg.phase_margin_deg,
                      "reduction": 100 * (1 - abs(closed[i_ref]) / abs(p.ew[i_ref, 0, 0]))}
        if check_stability:  # eigenvalues of three 256-state loops: only for the candidates, not in the search
            out["stable"] = all(spectral_radius(closed_loop_matrix(m, OBSERVATIONS, COMMANDS, K)) < 1 for m in models)
        return out

    front = []
    rng = np.random.default_rng(0)
    for gm_min, pm_min in pairs:
        def cost(k):
            e = evaluate(k, check_stability=False)
            penalty = sum(max(0.0, gm_min - e[u]["gm"]) + max(0.0, pm_min - e[u]["pm"]) for u in (30, 40, 50))
            return -e[30]["reduction"] + 50.0 * penalty
        best = None
        start = time.perf_counter()
        for _ in range(args.starts):
            r = minimize(cost, rng.normal(0.0, 0.3, len(OBSERVATIONS)), method="Nelder-Mead",
                         options={"maxiter": max_iter, "xatol": 1e-4, "fatol": 1e-3})
            if (best is None or r.fun < best.fun) and evaluate(r.x)["stable"]:
                best = r
        if best is None:
            front.append({"gm_min_db": gm_min, "pm_min_deg": pm_min, "feasible": False, "stable_found": False})
            continue
        e = evaluate(best.x)
        feasible = e["stable"] and all(e[u]["gm"] >= gm_min - 0.05 and e[u]["pm"] >= pm_min - 0.5 for u in (30, 40, 50))
        front.append({"gm_min_db": gm_min, "pm_min_deg": pm_min, "feasible": bool(feasible),
                      "reduction_pct_30ms": e[30]["reduction"],
                      "margins": {f"{u}ms": {"gm_db": e[u]["gm"], "pm_deg": e[u]["pm"]} for u in (30, 40, 50)},
                      "gain_normalised": best.x.tolist(), "wall_s": time.perf_counter() - start})
        print(json.dumps(front[-1]), file=sys.stderr)
    print(json.dumps({"observations": OBSERVATIONS, "reference_hz": args.reference_hz, "front": front}, indent=1))


if __name__ == "__main__":
    main()
