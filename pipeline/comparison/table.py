"""The comparison table: one row per controller, as an xarray dataset (``controller`` dimension) for netCDF, and
the tidy per-airspeed tables (one row per controller and airspeed, and per channel for the margins) as CSV for
``dvc plots``.

Built from the per-controller entries of the stage's summary (flat keys of the scenario functions, the tunnel
and the linear checks), so the JSON, the netCDF and the CSV hold the same numbers. Missing values (no crossing
for a margin, a scenario not run) are NaN in the netCDF and empty cells in the CSV.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from pipeline.baselines.evaluation import MARGIN_COLUMNS, margin_rows
from pipeline.io import metric_keys as keys

ATTRIBUTES = ("kind", "family", "actuator_set", "design_effort", "design_source")


def reduction_cases(reference_hz: float) -> dict[str, str]:
    """Case label -> metric key of the WRBM reduction at the reference frequency, in table order."""
    return {"linear_1gen": keys.wrbm_reduction(reference_hz, 1, linear_plant=True),
            "nonlinear_1gen": keys.wrbm_reduction(reference_hz, 1),
            "nonlinear_2gen": keys.wrbm_reduction(reference_hz, 2),
            "tunnel_1gen": keys.wrbm_reduction(reference_hz, 1, source="tunnel"),
            "tunnel_2gen": keys.wrbm_reduction(reference_hz, 2, source="tunnel")}


def _value(entry: dict, key: str) -> float:
    value = entry.get(key)
    return float("nan") if value is None else float(value)


def comparison_table(entries: dict[str, dict], airspeeds, gradient_keys, reference_hz: float) -> xr.Dataset:
    """The table of ``entries`` (name -> metrics entry) with dims ``controller``, ``case`` (reduction
    scenarios), ``airspeed`` [m/s], ``gradient`` (1-cos H, e.g. ``H1.5m``) and ``plant`` (calm air)."""
    names = list(entries)
    speeds = [float(u) for u in airspeeds]
    cases = reduction_cases(reference_hz)

    def per_speed(name: str) -> np.ndarray:
        return np.array([[_value(entries[n], keys.per_airspeed(name, u)) for u in speeds] for n in names])

    def var(dims, values, units, description):
        return (dims, np.asarray(values), {"units": units, "description": description})

    stable = np.array([[bool(entries[n][keys.per_airspeed("closed_loop_stable", u)]) for u in speeds]
                       for n in names], np.int8)
    data = {
        "wrbm_reduction_pct": var(("controller", "case"),
                                  [[_value(entries[n], key) for key in cases.values()] for n in names], "%",
                                  f"WRBM peak-to-peak reduction at {reference_hz:g} Hz, harmonic gust"),
        "chirp_max_attenuation_db": var(("controller", "airspeed"), per_speed("chirp_max_attenuation_db"), "dB",
                                        "largest WRBM attenuation over the training chirp (coherence-gated)"),
        "chirp_max_attenuation_frequency_hz": var(("controller", "airspeed"),
                                                  per_speed("chirp_max_attenuation_frequency_hz"), "Hz",
                                                  "frequency of the largest attenuation"),
        "chirp_max_amplification_db": var(("controller", "airspeed"), per_speed("chirp_max_amplification_db"),
                                          "dB", "largest WRBM amplification over the training chirp"),
        "chirp_max_amplification_frequency_hz": var(("controller", "airspeed"),
                                                    per_speed("chirp_max_amplification_frequency_hz"), "Hz",
                                                    "frequency of the largest amplification"),
        "closed_loop_stable": var(("controller", "airspeed"), stable, "1",
                                  "linearised closed loop stable (1) or unstable (0)"),
        "spectral_radius": var(("controller", "airspeed"), per_speed("spectral_radius"), "1",
                               "largest closed-loop pole magnitude (linearised, discrete)"),
        "gain_margin_db": var(("controller", "airspeed"), per_speed("gain_margin_db"), "dB",
                              "smallest loop-at-a-time gain margin at the plant input (NaN: no phase crossing)"),
        "phase_margin_deg": var(("controller", "airspeed"), per_speed("phase_margin_deg"), "degree",
                                "smallest loop-at-a-time phase margin at the plant input (NaN: no gain crossing)"),
        "one_minus_cos_peak_wrbm_reduction_pct": var(
            ("controller", "gradient"),
            [[_value(entries[n].get("one_minus_cos_peak_wrbm_reduction_pct", {}), g) for g in gradient_keys]
             for n in names], "%", "reduction of the peak |WRBM| of the 1-cos gust response"),
        "chirp_rms_flap_deg": var(("controller",), [_value(entries[n], "chirp_rms_flap_deg") for n in names], "degree",
                                  "RMS realised deflection over the chirp, largest over the flaps"),
        "chirp_rms_flap_rate_degs": var(("controller",), [_value(entries[n], "chirp_rms_flap_rate_degs")
                                                          for n in names], "degree/s",
                                        "RMS flap rate over the chirp, largest over the flaps"),
        "calm_air_flap_offset_deg": var(("controller", "plant"),
                                        [[_value(entries[n], f"calm_air_flap_offset_deg_{p}")
                                          for p in ("linear", "nonlinear")] for n in names], "degree",
                                        "mean deflection of the flap farthest from zero in calm air"),
        "calm_air_flap_std_deg": var(("controller", "plant"),
                                     [[_value(entries[n], f"calm_air_flap_std_deg_{p}")
                                       for p in ("linear", "nonlinear")] for n in names], "degree",
                                     "largest standard deviation of a flap deflection in calm air"),
    }
    coords = {"controller": ("controller", names, {"units": "1"}),
              "case": ("case", list(cases), {"units": "1", "description": "plant and generator count"}),
              "airspeed": ("airspeed", speeds, {"units": "m/s"}),
              "gradient": ("gradient", list(gradient_keys), {"units": "1", "description": "1-cos gradient H"}),
              "plant": ("plant", ["linear", "nonlinear"], {"units": "1"})}
    for attr in ATTRIBUTES:
        coords[attr] = ("controller", [str(entries[n][attr]) for n in names], {"units": "1"})
    return xr.Dataset(data, coords=coords)


# ---- tidy tables for `dvc plots` -----------------------------------------------------------------------------

#: The identifying columns after ``controller``.
IDENTITY_COLUMNS = ("kind", "family", "actuator_set")
#: Per-airspeed keys ``<stem>_<U>ms`` of a controller entry: columns of :func:`per_airspeed_table`.
PER_AIRSPEED_STEMS = ("closed_loop_stable", "spectral_radius", "gain_margin_db", "phase_margin_deg",
                      "first_mode_damping", "chirp_max_attenuation_db", "chirp_max_attenuation_frequency_hz",
                      "chirp_max_amplification_db", "chirp_max_amplification_frequency_hz")
#: Keys of the exact linearised-loop evaluation per airspeed (``linear_analysis``), as columns ``linear_<key>``.
LINEAR_ANALYSIS_KEYS = ("wrbm_reduction_pct_at_reference", "max_attenuation_db", "max_amplification_db")


def _ordered(summary: dict) -> list[tuple[str, dict]]:
    entries = summary["controllers"]
    order = summary.get("controller_order") or list(entries)
    return [(name, entries[name]) for name in order]


def per_airspeed_table(summary: dict) -> tuple[list[str], list[list]]:
    """``(columns, rows)``: one row per controller (in ``controller_order``) and airspeed of ``summary``
    (the stage's summary, or its headline ``metrics/controllers.json``: the ``linear_*`` columns are then empty).

    Columns: ``controller``, :data:`IDENTITY_COLUMNS`, ``airspeed_ms`` [m/s], :data:`PER_AIRSPEED_STEMS`
    (closed-loop stability of the linearised loop, its spectral radius, the worst loop-at-a-time gain [dB] and
    phase [deg] margins, first-mode damping ratio, the largest WRBM attenuation and amplification [dB] over the
    chirp on the verification plant and their frequencies [Hz]) and ``linear_<key>`` for
    :data:`LINEAR_ANALYSIS_KEYS` (WRBM reduction [%] at the reference frequency, largest attenuation and
    amplification [dB] of the exact linearised loop).
    """
    columns = ["controller", *IDENTITY_COLUMNS, "airspeed_ms", *PER_AIRSPEED_STEMS,
               *(f"linear_{k}" for k in LINEAR_ANALYSIS_KEYS)]
    rows = []
    for name, e in _ordered(summary):
        linear = {float(x["airspeed_ms"]): x for x in e.get("linear_analysis", [])}
        for u in (float(u) for u in summary["airspeeds_ms"]):
            rows.append([name, *(e.get(k) for k in IDENTITY_COLUMNS), u,
                         *(e.get(keys.per_airspeed(stem, u)) for stem in PER_AIRSPEED_STEMS),
                         *(linear.get(u, {}).get(k) for k in LINEAR_ANALYSIS_KEYS)])
    return columns, rows


def margins_table(summary: dict) -> tuple[list[str], list[list]]:
    """``(columns, rows)``: the loop-at-a-time margins at the plant input, one row per controller, airspeed and
    command channel (``controller``, :data:`IDENTITY_COLUMNS`, ``airspeed_ms``, ``channel``, then gain margin
    [dB] and its frequency [Hz], phase margin [deg] and its frequency [Hz]; empty where the loop does not cross).
    Read from the full summary's ``linear_analysis``; the headline has none (no rows)."""
    columns = ["controller", *IDENTITY_COLUMNS, "airspeed_ms", "channel", *MARGIN_COLUMNS]
    rows = [[name, *(e.get(k) for k in IDENTITY_COLUMNS), *row]
            for name, e in _ordered(summary) for row in margin_rows(e.get("linear_analysis", []))]
    return columns, rows
