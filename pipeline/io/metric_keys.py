"""Metric keys: the one place where the names in ``metrics/*.json`` are spelled.

Metric keys are an interface (people script against them, ``dvc exp show`` and the report select them), so every
stage and the report configuration build them here. The grammar::

    [<source>_]wrbm_p2p_<loop>_nm_<frequency tag>[_<g>gen][_linear_plant]      peak-to-peak WRBM [N m]
    [<source>_]wrbm_reduction_pct_<frequency tag>[_<g>gen][_linear_plant]      1 - closed / open [%]
    <name>_<airspeed tag>                                                      a value per airspeed
    set_<actuator set>_<name>                                                  a value per actuator set (chirp)
    calm_air_<quantity>_<plant>[_<actuator set>]                               calm air, per plant and set

- ``<frequency tag>``: :func:`frequency_tag`, e.g. ``8p6hz`` for 8.6 Hz (``.`` cannot appear in a DVC metric
  path, so it is spelled ``p``);
- ``<airspeed tag>``: :func:`airspeed_tag`, e.g. ``30ms`` for 30 m/s;
- ``<loop>``: ``open`` (GLA off) or ``closed`` (GLA on);
- ``<source>``: none for the pipeline's own simulation (``verify``, ``train``, ``controllers``), ``exp`` for a
  wind-tunnel campaign, ``sim`` for the simulation of that campaign's test points (``compare``), ``tunnel`` for
  the virtual tunnel of the ``controllers`` stage;
- ``_<g>gen``: one or two gust generators (the gust amplitude), absent where only one amplitude is run;
- ``_linear_plant``: the linear training plant instead of the nonlinear verification plant;
- ``<plant>``: ``linear`` or ``nonlinear``; ``_<actuator set>`` is absent for the nominal set.

The reference frequency in the keys is the wing's first bending frequency (``reference_frequency_hz`` of
``metrics/model.json``), so a wing with another first bending frequency gets other keys; 8.6 Hz for the built-in
demonstrator. Renamed keys are listed in ``docs/metric-keys.md``.

Templates (:func:`expand`) let configuration name keys without knowing the wing: ``{ref}`` is the frequency tag
of the reference frequency, ``{ref_hz}`` its value in Hz for labels, ``{U_design}``/``{U_max}`` the airspeed tags
of the design and the highest assembled airspeed (``{U_design_ms}``/``{U_max_ms}`` their values in m/s), and a
template with ``{U}`` stands for one key per assembled airspeed (:func:`expand_per_airspeed`).
"""

from __future__ import annotations

import math
import re
import string
from dataclasses import dataclass
from typing import Sequence

from pipeline.io.errors import ConfigError

LOOPS = ("open", "closed")
SOURCES = (None, "exp", "sim", "tunnel")


def _number(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{what}: expected a finite non-negative number, found {value!r}")
    return value


def frequency_tag(frequency_hz: float) -> str:
    """``8.6 -> "8p6hz"``, ``12.0 -> "12hz"``: the frequency as in ``f"{f:g}"``, ``.`` spelled ``p``."""
    return f"{_number(frequency_hz, 'frequency_hz'):g}".replace(".", "p") + "hz"


def airspeed_tag(airspeed_ms: float) -> str:
    """``30.0 -> "30ms"``, ``32.5 -> "32p5ms"``."""
    return f"{_number(airspeed_ms, 'airspeed_ms'):g}".replace(".", "p") + "ms"


def per_airspeed(name: str, airspeed_ms: float) -> str:
    """``per_airspeed("gain_margin_db", 30) -> "gain_margin_db_30ms"``."""
    return f"{name}_{airspeed_tag(airspeed_ms)}"


def per_actuator_set(name: str, actuator_set: str) -> str:
    """``per_actuator_set("max_amplification_db", "flaps34") -> "set_flaps34_max_amplification_db"``."""
    return f"set_{_name(actuator_set, 'actuator_set')}_{name}"


PLANTS = ("linear", "nonlinear")


def calm_air(quantity: str, plant: str, actuator_set: str | None = None) -> str:
    """Key of a calm-air metric: ``calm_air("flap_std_deg", "nonlinear") -> "calm_air_flap_std_deg_nonlinear"``;
    a policy other than the nominal one gets its set appended (``..._nonlinear_flaps34``)."""
    if plant not in PLANTS:
        raise ValueError(f"plant: expected one of {PLANTS}, found {plant!r}")
    suffix = "" if actuator_set is None else f"_{_name(actuator_set, 'actuator_set')}"
    return f"calm_air_{quantity}_{plant}{suffix}"


def training_model(key: str) -> str:
    """The same quantity on the training model's loop (the ASE model's own actuators, ideal sensors) instead of
    the implementation loop: ``training_model("gain_margin_db_30ms") -> "training_model_gain_margin_db_30ms"``
    (issue 20: margins without a prefix are those of the deployed loop)."""
    return f"training_model_{key}"


def limit_cycle(quantity: str, probe: str) -> str:
    """Key of a limit-cycle probe (issue 20): ``limit_cycle("flap_std_deg", "calm_40ms") ->
    "limit_cycle_flap_std_deg_calm_40ms"``; probes ``calm_<U>ms``, ``calm_max``, ``chirp_tail``,
    ``tail_H<h>m``, ``max`` (the largest of them all)."""
    return f"limit_cycle_{_name(quantity, 'quantity')}_{_name(probe, 'probe')}"


def gradient_tag(gradient_m: float) -> str:
    """``0.5 -> "H0p5m"``: a 1-cos gust gradient H [m] in a key."""
    return "H" + f"{_number(gradient_m, 'gradient_m'):g}".replace(".", "p") + "m"


def gradient_label(gradient_m: float) -> str:
    """``0.5 -> "H0.5m"``, ``1.0 -> "H1m"``: a 1-cos gust gradient H [m] as the key of a per-gradient table
    (``one_minus_cos_attenuation_db: {"H0.5m": ...}``, the per-gradient columns of the controllers table).

    Unlike :func:`gradient_tag` it keeps the ``.``: these labels were written so before the keys got one
    builder and are kept as they are (an interface); :func:`gradient_of_label` reads them back."""
    return f"H{_number(gradient_m, 'gradient_m'):g}m"


def gradient_of_label(label: str) -> float:
    """The gradient H [m] of a :func:`gradient_label`: ``"H0.5m" -> 0.5``."""
    if not (isinstance(label, str) and label.startswith("H") and label.endswith("m")):
        raise ValueError(f"expected a gust-gradient label 'H<metres>m', found {label!r}")
    return float(label[1:-1])


def per_gradient(name: str, gradient_m: float) -> str:
    """``per_gradient("one_minus_cos_attenuation_db", 0.5) -> "one_minus_cos_attenuation_db_H0.5m"``: a value
    per 1-cos gust gradient as one flat key (the training gates' quantities)."""
    return f"{name}_{gradient_label(gradient_m)}"


def generators_tag(generators: int) -> str:
    """``1 -> "1gen"``: the number of gust generators (one or two: the gust amplitude) in a key."""
    if int(generators) not in (1, 2):
        raise ValueError(f"generators: expected 1 or 2, found {generators!r}")
    return f"{int(generators)}gen"


def per_generators(name: str, generators: int) -> str:
    """``per_generators("harmonic_flap_saturated_fraction", 2) -> "harmonic_flap_saturated_fraction_2gen"``."""
    return f"{name}_{generators_tag(generators)}"


def envelope_min(name: str) -> str:
    """``envelope_min("gain_margin_db") -> "gain_margin_db_min_envelope"``: the worst of a per-airspeed
    quantity over the envelope grid (``flow.envelope_airspeeds_ms``)."""
    return f"{_name(name, 'name')}_min_envelope"


def sequential_segment(index: int, label: str, *, linear_plant: bool = False) -> str:
    """Key of the steady peak-to-peak WRBM [N m] of segment ``index`` (0, 1, ...) of the sequential-activation
    run (Fig. 14), ``label`` naming its active controller: ``sequential_segment(0, "off") ->
    "sequential_wrbm_p2p_nm_0_off"``; ``_linear_plant`` appended for the linear training plant."""
    return f"sequential_wrbm_p2p_nm_{int(index)}_{label}" + ("_linear_plant" if linear_plant else "")


def _name(value: str, what: str) -> str:
    if not isinstance(value, str) or not value or re.search(r"[.\s]", value):
        raise ValueError(f"{what}: expected a name without '.' or spaces (a DVC metric path), found {value!r}")
    return value


def _suffix(generators: int | None, linear_plant: bool) -> str:
    out = ""
    if generators is not None:
        out += f"_{generators_tag(generators)}"
    if linear_plant:
        out += "_linear_plant"
    return out


def _prefix(source: str | None) -> str:
    if source not in SOURCES:
        raise ValueError(f"source: expected one of {SOURCES}, found {source!r}")
    return "" if source is None else f"{source}_"


def wrbm_p2p(loop: str, frequency_hz: float, generators: int | None = None, *, source: str | None = None,
             linear_plant: bool = False) -> str:
    """Key of a steady peak-to-peak WRBM [N m], e.g. ``wrbm_p2p_open_nm_8p6hz_1gen``."""
    if loop not in LOOPS:
        raise ValueError(f"loop: expected one of {LOOPS}, found {loop!r}")
    return f"{_prefix(source)}wrbm_p2p_{loop}_nm_{frequency_tag(frequency_hz)}{_suffix(generators, linear_plant)}"


def wrbm_reduction(frequency_hz: float, generators: int | None = None, *, source: str | None = None,
                   linear_plant: bool = False) -> str:
    """Key of a WRBM peak-to-peak reduction [%], e.g. ``wrbm_reduction_pct_8p6hz_1gen``."""
    return f"{_prefix(source)}wrbm_reduction_pct_{frequency_tag(frequency_hz)}{_suffix(generators, linear_plant)}"


def flap_wrbm_authority(frequency_hz: float) -> str:
    """Key of the per-flap |WRBM / flap command| at one frequency (``metrics/model.json``)."""
    return f"flap_wrbm_authority_{frequency_tag(frequency_hz)}"


# ---- templates for configuration (the report) -------------------------------------------------------------
@dataclass(frozen=True)
class KeyContext:
    """What a key template may refer to: the run's reference frequency and its airspeeds."""

    reference_hz: float
    airspeeds_ms: tuple[float, ...]
    design_airspeed_ms: float

    def fields(self) -> dict[str, str]:
        return {"ref": frequency_tag(self.reference_hz), "ref_hz": f"{self.reference_hz:g}",
                "U_design": airspeed_tag(self.design_airspeed_ms), "U_design_ms": f"{self.design_airspeed_ms:g}",
                "U_max": airspeed_tag(max(self.airspeeds_ms)), "U_max_ms": f"{max(self.airspeeds_ms):g}",
                "airspeeds_ms": " / ".join(f"{u:g}" for u in self.airspeeds_ms)}


def _placeholders(template: str) -> list[str]:
    return [name for _, name, _, _ in string.Formatter().parse(template) if name is not None]


def expand(template: str, context: KeyContext, source: str = "template") -> str:
    """``template`` with its ``{placeholders}`` filled from ``context`` (see the module docstring).

    An unknown placeholder is a :class:`ConfigError` naming ``source`` (the config key of the template)."""
    values = context.fields()
    try:
        names = _placeholders(template)
    except ValueError as exc:
        raise ConfigError(source, "template", "balanced {placeholders}", f"{template!r} ({exc})") from None
    unknown = [n for n in names if n not in values]
    if unknown:
        raise ConfigError(source, "template", f"placeholders among {sorted(values) + ['U']}",
                          f"{template!r} uses {unknown}")
    return template.format(**values)


def expand_per_airspeed(templates: Sequence[str], context: KeyContext, source: str = "template") -> list[str]:
    """Each template, expanded; one containing ``{U}`` becomes one key per airspeed of ``context`` (ascending)."""
    out = []
    for template in templates:
        if "U" in _placeholders(template):
            for u in sorted(context.airspeeds_ms):
                out.append(expand(template.replace("{U}", airspeed_tag(u)), context, source))
        else:
            out.append(expand(template, context, source))
    return out


# ---- history -------------------------------------------------------------------------------------------------
WRBM_KEY = re.compile(r"^((exp|sim|tunnel)_)?wrbm_(p2p_(open|closed)_nm|reduction_pct)_\d+(p\d+)?hz(_[12]gen)?"
                      r"(_linear_plant)?$")
"""Every WRBM peak-to-peak and reduction key at a frequency, as :func:`wrbm_p2p` and :func:`wrbm_reduction`
spell them."""

RENAMED = {
    # metrics file: {old key: new key}, for the demonstrator's reference frequency 8.6 Hz (issue 12)
    "model.json": {"wrbm_p2p_nm_1gen_8p6hz": "wrbm_p2p_open_nm_8p6hz_1gen",
                   "wrbm_p2p_nm_2gen_8p6hz": "wrbm_p2p_open_nm_8p6hz_2gen"},
    "train_<set>.json": {"wrbm_p2p_open_8p6hz_nm": "wrbm_p2p_open_nm_8p6hz",
                         "wrbm_p2p_closed_8p6hz_nm": "wrbm_p2p_closed_nm_8p6hz"},
    "compare.json": {f"{side}_wrbm_p2p_nm_8p6hz_{g}gen_{loop}": f"{side}_wrbm_p2p_{loop}_nm_8p6hz_{g}gen"
                     for side in ("exp", "sim") for g in (1, 2) for loop in LOOPS},
    "controllers.json (controllers.<name>)": {f"tunnel_wrbm_p2p_nm_8p6hz_{g}gen_{loop}":
                                              f"tunnel_wrbm_p2p_{loop}_nm_8p6hz_{g}gen"
                                              for g in (1, 2) for loop in LOOPS},
}
"""Metric keys renamed when the keys got one builder (old -> new); documented in ``docs/metric-keys.md``."""


# ---- the headline: what the DVC metrics files hold ------------------------------------------------------------
_F = r"\d+(p\d+)?hz"      # a frequency tag (frequency_tag)
_U = r"\d+(p\d+)?ms"      # an airspeed tag (airspeed_tag)

HEADLINE: dict[str, object] = {
    "demonstrator.json": ["n_modes", "n_panels"],
    "rig.json": ["sample_rate_hz"],
    "model.json": ["first_bending_hz", "reference_frequency_hz", rf"wrbm_p2p_open_nm_{_F}_[12]gen", "flutter_status",
                   "divergence_status", "n_states"],
    "actuators.json": ["source"],
    "windtunnel.json": ["runs"],
    "compare.json": [rf"exp_wrbm_reduction_pct_{_F}_[12]gen", rf"sim_wrbm_reduction_pct_{_F}_1gen", "n_rejected",
                     "rate_limit_wrbm_increase_pct"],
    "verify.json": [rf"wrbm_reduction_pct_{_F}_[12]gen", "gain_margin_db", "phase_margin_deg",
                    rf"chirp_max_(attenuation|amplification)_db_{_U}", "calm_air_flap_std_deg_nonlinear",
                    "sequential_max_switch_overshoot_pct", "rate_limit_wrbm_increase_pct",
                    # the deployed loop (issue 20): stable over the envelope, its worst margins, no limit cycle
                    "implementation_loop_stable_envelope", "gain_margin_db_min_envelope",
                    "phase_margin_deg_min_envelope", "disk_phase_margin_deg_min_envelope",
                    "limit_cycle_flap_std_deg_max", "limit_cycle_hf_flap_rms_deg_max"],
    "train_*.json": [rf"wrbm_reduction_pct_{_F}", "selected_passes_gates"],
    "baselines.json": ["reference_frequency_hz"],
    "controllers.json": ["reference_frequency_hz"],
    "pipeline.json": ["findings_agree_count", "findings_better_count", "findings_worse_count", "findings_count"],
}
"""What each DVC metrics file ``metrics/<file>`` holds of its stage's full summary ``metrics/summaries/<file>``
(the same key paths; :func:`pipeline.io.headline.select` reads the specs: key names or regular expressions of a
mapping, ``{key: sub-spec}`` to recurse, ``{"*": sub-spec}`` for every entry, ``True`` for all of it): the
numbers a person compares across experiments (``dvc metrics show``/``diff``, ``dvc exp show``): about 40 keys,
so that ``dvc metrics show`` (one padded column per key, one row per file) stays under 20 kB. Everything else -- seed statistics, per-controller and per-flap tables, raw estimators, per-airspeed detail
-- is in the summary file only (a DVC output for ``dvc plots``/pandas, read by the report). A new key lands in
the summary; list it here to make it a headline number. File names are ``fnmatch`` patterns; a file not listed
keeps everything."""


def headline_spec(file_name: str):
    """The :data:`HEADLINE` spec of metrics file ``file_name`` (a file not listed keeps everything: ``True``)."""
    import fnmatch

    return next((spec for pattern, spec in HEADLINE.items() if fnmatch.fnmatchcase(file_name, pattern)), True)
