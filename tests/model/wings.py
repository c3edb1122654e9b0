"""Wing definitions for the model tests: a uniform rectangular cantilever and a coarse demonstrator."""

from __future__ import annotations

import copy

from omegaconf import OmegaConf

from pipeline.config import compose_config
from pipeline.model.wing import Wing, wing_from_config


def uniform_wing_config(span=2.0, chord=0.3, EI=1000.0, EI_in=1.0e5, GJ=500.0, EA=1.0e8, m=2.0, I_ea=0.01,
                        elastic_axis=0.4, cg=0.4, n_elements=20, n_modes=8, spanwise_panels=20, chordwise_panels=8,
                        kred=(0.0, 0.1, 0.2)) -> dict:
    """A uniform, straight, rectangular wing in the format of conf/wing."""
    def both(v):
        return [v, v]

    return {
        "name": "uniform",
        "reference_chord_m": chord,
        "stations": {
            "y_m": [0.0, span], "leading_edge_x_m": both(0.0), "chord_m": both(chord), "dihedral_deg": both(0.0),
            "elastic_axis": both(elastic_axis), "centre_of_gravity": both(cg), "EI_out_of_plane_Nm2": both(EI),
            "EI_in_plane_Nm2": both(EI_in), "GJ_Nm2": both(GJ), "EA_N": both(EA), "mass_per_length_kgm": both(m),
            "inertia_about_ea_kgm": both(I_ea),
        },
        "structure": {"n_elements": n_elements, "n_modes": n_modes, "modal_damping": 0.02},
        "stability_sweep": {"airspeed_min_ms": 10.0, "airspeed_max_ms": 80.0, "airspeed_step_ms": 1.0},
        "aero": {"spanwise_panels": spanwise_panels, "chordwise_panels": chordwise_panels,
                 "reduced_frequencies": list(kred)},
        "flaps": [{"name": f"flap{i + 1}", "y_start_m": span * (0.3 + 0.15 * i), "y_end_m": span * (0.45 + 0.15 * i),
                   "chord_fraction": 0.25} for i in range(4)],
        "sensors": [{"name": f"{s}{side}", "y_m": span * s / 5.5, "chord_position": 0.15 if side == "a" else 0.7}
                    for s in range(1, 6) for side in "ab"],
    }


def uniform_wing(**kwargs) -> Wing:
    return wing_from_config(uniform_wing_config(**kwargs))


def coarse_demonstrator_config(n_modes=8, spanwise_panels=14, chordwise_panels=8) -> dict:
    """The demonstrator wing of conf/ with coarser panels and fewer modes (fast tests of the full chain)."""
    cfg = OmegaConf.to_container(compose_config().wing, resolve=True)
    cfg = copy.deepcopy(cfg)
    cfg["structure"]["n_modes"] = n_modes
    cfg["aero"]["spanwise_panels"] = spanwise_panels
    cfg["aero"]["chordwise_panels"] = chordwise_panels
    return cfg
