"""The elements of the flap actuator chain, as one table (paper Table 1; issue 22).

Every place that lists the chain's elements -- the parameter record, the per-run parameters of the bank, its
compiled form, the nominal values of ``conf/actuators``, the training switches and scatters of ``train.plant``,
the rig's true-parameter spreads, the identification's tolerances and physical bounds, the identify metrics --
derives its list from :data:`CHAIN`. A new element is one row here plus its physics (the NumPy block in
:class:`pipeline.sim.actuators.ActuatorBank`, the compiled block in :mod:`pipeline.sim.compiled`) and, if the rig
can measure it, the line of the identification that measures it.

Why the table lives in ``pipeline.settings`` and not beside the blocks in ``pipeline.sim``: the config schema
(:mod:`pipeline.settings.actuators`, :mod:`pipeline.settings.train`) is generated from it, and the settings are
the layer below the simulation (a layer imports only from below). It is plain data -- names, units, kinds --
and no physics; the blocks stay code in ``pipeline.sim``.

Why the schema is generated (``dataclasses.make_dataclass``, :func:`schema`) rather than written out and held
equal to the table by a test: a hand-written schema is a second list, and adding an element would touch the
settings modules, every ``conf/`` file of the groups and their tests again -- the scatter this table ends. The
generated dataclasses are ordinary dataclasses (``dataclasses.fields`` lists them, OmegaConf types them, the
field metadata carries the checks and the docs), and ``python -m pipeline.config compose`` writes them into
``params.yaml`` where a reader sees every key.

Orders: the table is in the order of Table 1 (the order of :class:`~pipeline.sim.actuators.ActuatorParams`, of
the configs and of the identified file); :data:`SIGNAL_ORDER` is the order a command passes the blocks
(``position``), which is also the order of the training switches.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, List

from pipeline.settings.fields import flag, non_negative, positive, value

DEG = math.pi / 180.0
"""Degrees -> radians, the factor of ``math.radians`` (the same double: ``x * DEG == math.radians(x)``)."""
RAD = 180.0 / math.pi
"""Radians -> degrees, the factor of ``math.degrees`` (not ``1 / DEG``, which differs in the last bit)."""

SCATTER_KINDS = ("relative", "gain_db", "steps")
"""How ``train.plant.scatter`` draws an element per episode (see :class:`Scatter`)."""


@dataclass(frozen=True)
class Scatter:
    """How one element's value is spread: a key of a config group, the kind of spread and its doc.

    Kinds of the training scatter (``train.plant.scatter.<key>``, drawn per episode and copy):

    - ``relative``: a float ``r`` in [0, 1); the value times ``U(1 - r, 1 + r)``, per flap;
    - ``gain_db``: ``[lo, hi]`` dB; the value times ``10^(U(lo, hi)/20)``, per flap;
    - ``steps``: ``[lo, hi]`` whole samples of the model's ``dt`` added to the (rounded) value, the same for
      every flap of a copy.

    Kinds of the rig's true-parameter spread (``rig.truth_spread.<key>``, drawn once per flap):

    - ``relative``: the nominal value times ``1 + U(-w, w)``;
    - ``absolute``: the nominal value plus ``U(-w, w)``, in the config's unit (``label``'s).
    """

    key: str
    kind: str
    doc: str = ""


@dataclass(frozen=True)
class ChainElement:
    """One element of the actuator chain and every name it has outside the block that computes it.

    Attributes
    ----------
    name : short name, e.g. ``"lag"``.
    param : field of :class:`~pipeline.sim.actuators.ActuatorParams` and key of the identified file, in SI
        units (``unit``).
    unit : SI unit of ``param``: ``s``, ``rad``, ``rad/s`` or ``1``.
    label : the element in the config's units: the key of ``conf/actuators`` (where ``nominal``), of
        ``identify.acceptance`` and ``identify.bounds``, and of ``metrics/actuators.json``.
    to_si : factor from ``label``'s unit to ``unit`` (:data:`DEG` for degrees, else 1).
    doc : what the nominal value is, in ``label``'s unit (the schema's doc).
    position : place in the signal chain, 1 = first after the command (see :data:`SIGNAL_ORDER`).
    default : the parameter record's default; None = the element is off.
    nominal : whether ``conf/actuators`` (Table 1) gives a nominal value ``label``; else the nominal is
        ``default`` (the scaling: Table 1 has none).
    switch : the ``train.plant`` flag that keeps (true) or drops the element in training; None = always kept.
    scatter : its ``train.plant.scatter`` entry, or None.
    per_run : whether :meth:`~pipeline.sim.actuators.ActuatorBank.vary_runs` can set it run by run.
    truth_spread : its ``rig.truth_spread`` entry (the synthetic rig's true parameters).
    tolerance : kind of its ``identify.acceptance`` bound on identified minus true: ``rel`` (the error over the
        true value) or ``abs`` (the error, in ``label``'s unit). A ``rel`` bound of a zero truth is the limit:
        only an exact value passes, and the metrics report no relative error.
    tolerance_doc : the acceptance bound's doc.
    acceptance : the default of that bound (``identify.acceptance.<label>``; ``conf/identify`` may override it).
    bounds_doc : the physical bounds' doc (``identify.bounds``, ``[min, max]`` in ``label``'s unit).
    bounds : the default ``[min, max]`` of a real flap actuator (``identify.bounds.<label>``).
    identified_by : the rig test that identifies it (``static``, ``frf``, ``step``, ``cyclic``).
    sign : the values it may take: ``positive`` (> 0, its nominal; 0 would not be that element),
        ``non_negative`` (>= 0; 0 = off) or ``any`` (a signed value, e.g. an offset).
    required : whether an identified file must give it; False for an element added after such files were
        written (absent there = ``default``).
    step_flag : the switch of its block in :meth:`~pipeline.sim.actuators.ActuatorBank.step_parameters` and in
        the compiled step (``use_...``).
    step_values : the other step parameters its block uses (per-flap arrays; the compiled table's fields).
    """

    name: str
    param: str
    unit: str
    label: str
    to_si: float
    doc: str
    position: int
    default: float | None
    nominal: bool
    switch: str | None
    scatter: Scatter | None
    per_run: bool
    truth_spread: Scatter
    tolerance: str
    tolerance_doc: str
    acceptance: float
    bounds_doc: str
    bounds: tuple[float, float]
    identified_by: str
    sign: str
    required: bool
    step_flag: str
    step_values: tuple[str, ...]

    @property
    def from_si(self) -> float:
        """Factor from ``unit`` (SI) to ``label``'s unit."""
        return RAD if self.to_si == DEG else 1.0 / self.to_si

    def nominal_value(self, actuators_cfg: Any) -> float | None:
        """The nominal value in ``label``'s unit from the ``actuators`` group (``default`` where Table 1 has
        none)."""
        if not self.nominal:
            return None if self.default is None else self.default * self.from_si
        return float(getattr(actuators_cfg, self.label))

    def nominal_si(self, actuators_cfg: Any) -> float | None:
        """The nominal value in SI units (``unit``) from the ``actuators`` group (``default`` where Table 1 has
        none)."""
        if not self.nominal:
            return self.default
        return self.nominal_value(actuators_cfg) * self.to_si  # times 1.0 is exact


CHAIN: tuple[ChainElement, ...] = (
    ChainElement(
        name="lag", param="time_constant_s", unit="s", label="time_constant_s", to_si=1.0,
        doc="first-order lag tau [s]", position=3, default=None, nominal=True, switch="lag",
        scatter=Scatter("time_constant", "relative", "tau x U(1 - r, 1 + r), per flap"), per_run=True,
        truth_spread=Scatter("time_constant_rel", "relative"), tolerance="rel", tolerance_doc="relative",
        acceptance=0.05, bounds_doc="first-order lag tau [s] (Table 1: 11 ms)", bounds=(0.002, 0.1),
        identified_by="frf", sign="positive", required=True,
        step_flag="use_lag", step_values=("pole", "lag_gain")),
    ChainElement(
        name="dead time", param="dead_time_s", unit="s", label="dead_time_s", to_si=1.0,
        doc="[s]", position=1, default=None, nominal=True, switch="dead_time",
        scatter=Scatter("dead_time_steps", "steps", "actuator dead time + U{lo..hi} whole samples of the model's "
                                                    "dt, the same for every flap of a copy"), per_run=True,
        truth_spread=Scatter("dead_time_s", "absolute", "[s]"), tolerance="abs", tolerance_doc="absolute [s]",
        acceptance=0.001, bounds_doc="[s] (Table 1: 6 ms)", bounds=(0.0, 0.03),
        identified_by="step", sign="non_negative", required=True,
        step_flag="use_delay", step_values=("delays", "buffer_length")),
    ChainElement(
        name="position limit", param="position_limit_rad", unit="rad", label="position_limit_deg", to_si=DEG,
        doc="+/- saturation [deg]", position=5, default=None, nominal=True, switch="position_limit",
        scatter=None, per_run=False,
        truth_spread=Scatter("position_limit_deg", "absolute", "[deg]"), tolerance="abs", tolerance_doc="[deg]",
        acceptance=0.5, bounds_doc="[deg] (Table 1: 16 deg)", bounds=(2.0, 45.0),
        identified_by="static", sign="positive", required=True,
        step_flag="use_position_limit", step_values=("position_limit",)),
    ChainElement(
        name="rate limit", param="rate_limit_rads", unit="rad/s", label="rate_limit_degs", to_si=DEG,
        doc="+/- rate limit [deg/s]", position=4, default=None, nominal=True, switch="rate_limit",
        scatter=Scatter("rate_limit", "relative", "rate limit x U(1 - r, 1 + r)"), per_run=True,
        truth_spread=Scatter("rate_limit_rel", "relative"), tolerance="rel", tolerance_doc="relative",
        acceptance=0.05, bounds_doc="[deg/s] (Table 1: 700 deg/s)", bounds=(50.0, 5000.0),
        identified_by="step", sign="positive", required=True,
        step_flag="use_rate_limit", step_values=("max_step",)),
    ChainElement(
        name="backlash", param="backlash_rad", unit="rad", label="backlash_deg", to_si=DEG,
        doc="deadband width [deg]", position=6, default=None, nominal=True, switch="backlash",
        scatter=Scatter("backlash", "relative", "backlash x U(1 - r, 1 + r)"), per_run=True,
        truth_spread=Scatter("backlash_deg", "absolute", "[deg]"), tolerance="abs", tolerance_doc="[deg]",
        acceptance=0.2, bounds_doc="deadband width [deg] (Table 1: 1 deg)", bounds=(0.0, 3.0),
        identified_by="cyclic", sign="non_negative", required=True,
        step_flag="use_backlash", step_values=("half_backlash",)),
    ChainElement(
        name="scaling", param="scaling", unit="1", label="scaling", to_si=1.0,
        doc="realised deflection per commanded deflection [-]", position=2, default=1.0, nominal=False,
        switch=None,
        scatter=Scatter("loop_gain_db", "gain_db", "actuator deflection per command x 10^(U(lo, hi)/20) [dB]"),
        per_run=True, truth_spread=Scatter("scaling_rel", "relative"), tolerance="rel", tolerance_doc="relative",
        acceptance=0.01, bounds_doc="measured / commanded deflection [-]", bounds=(0.7, 1.3),
        identified_by="static", sign="positive", required=True,
        step_flag="use_scaling", step_values=("scaling",)),
)
"""The chain's elements, in the order of Table 1 (see the module docstring)."""

SIGNAL_ORDER: tuple[ChainElement, ...] = tuple(sorted(CHAIN, key=lambda element: element.position))
"""The elements in the order a command passes them: dead time, scaling, lag, rate limit, position limit,
backlash."""


def element(param: str) -> ChainElement:
    """The element whose parameter is ``param`` (e.g. ``"backlash_rad"``); KeyError naming the known ones."""
    for candidate in CHAIN:
        if candidate.param == param:
            return candidate
    raise KeyError(f"no chain element with parameter {param!r}; the chain has {[e.param for e in CHAIN]}")


def scattered(kind: str) -> tuple[ChainElement, ...]:
    """The elements with a training scatter of ``kind`` (one of :data:`SCATTER_KINDS`), in table order."""
    if kind not in SCATTER_KINDS:
        raise ValueError(f"scatter kind must be one of {SCATTER_KINDS}, got {kind!r}")
    return tuple(e for e in CHAIN if e.scatter is not None and e.scatter.kind == kind)


def actuator_scatter_active(spreads: Any) -> bool:
    """Whether ``spreads`` (``train.plant.scatter``, or an :class:`~pipeline.sim.scatter.EffectScatter`) draws
    the actuator chain's parameters per episode: a relative spread above 0 or a gain range other than 0 dB (the
    dead time's whole-sample range is the delays' own)."""
    return (any(getattr(spreads, e.scatter.key) > 0 for e in scattered("relative"))
            or any(tuple(float(v) for v in getattr(spreads, e.scatter.key)) != (0.0, 0.0)
                   for e in scattered("gain_db")))


# ---- the config schema's fields, generated from the table -----------------------------------------------------

FieldSpec = tuple  # (name, type, dataclasses.Field), as dataclasses.make_dataclass takes them


def scatter_field(e: ChainElement) -> FieldSpec:
    """``train.plant.scatter.<key>`` of element ``e``: the schema field of its kind, by default no spread (a
    new element's scatter needs no new key in the training configs)."""
    s = e.scatter
    if s.kind == "relative":
        return s.key, float, value(ge=0, lt=1, doc=s.doc, default=0.0)
    if s.kind == "gain_db":
        return s.key, List[float], dataclasses.field(default_factory=lambda: [0.0, 0.0], metadata={"doc": s.doc})
    return s.key, List[int], dataclasses.field(default_factory=lambda: [0, 0], metadata={"doc": s.doc})


def schema(name: str, module: str, doc: str, fields: Iterable[FieldSpec],
           methods: dict[str, Callable] | None = None) -> type:
    """A config dataclass ``name`` of ``module`` (its ``__name__``) with the given fields in this order, the
    docstring ``doc`` and ``methods`` (e.g. ``check``)."""
    cls = dataclasses.make_dataclass(name, list(fields), namespace={"__doc__": doc, **(methods or {})},
                                     kw_only=True)  # a required field may follow one with a default
    cls.__module__ = module  # where it is defined for pickle, OmegaConf's messages and the docs
    return cls


def nominal_fields() -> list[FieldSpec]:
    """``conf/actuators``' nominal values (Table 1) of the elements that have one."""
    check = {"positive": positive, "non_negative": non_negative, "any": lambda doc: value(doc=doc)}
    return [(e.label, float, check[e.sign](e.doc)) for e in CHAIN if e.nominal]


def truth_spread_fields() -> list[FieldSpec]:
    """``rig.truth_spread``: the half-width of each element's spread (relative, or in ``label``'s unit); by
    default none (the element's true value is its nominal one)."""
    return [(e.truth_spread.key, float, non_negative(e.truth_spread.doc, default=0.0)) for e in CHAIN]


def acceptance_fields() -> list[FieldSpec]:
    """``identify.acceptance``: the bound on identified minus true of each element, by default its row's
    ``acceptance`` (a new element needs no key in ``conf/identify``)."""
    return [(e.label, float, positive(e.tolerance_doc, default=e.acceptance)) for e in CHAIN]


def bounds_fields() -> list[FieldSpec]:
    """``identify.bounds``: ``[min, max]`` of each element on a real actuator (``label``'s unit), by default its
    row's ``bounds``."""
    def bounds_field(e: ChainElement) -> dataclasses.Field:
        check = value if e.sign == "any" else non_negative
        field = check(doc=e.bounds_doc, increasing=True)  # the checks' metadata; the default is a fresh list
        return dataclasses.field(default_factory=lambda: list(e.bounds), metadata=field.metadata)

    return [(e.label, List[float], bounds_field(e)) for e in CHAIN]


def switch_fields() -> list[FieldSpec]:
    """``train.plant``'s switches, in signal order (true keeps the element in training)."""
    return [(e.switch, Any, flag(True)) for e in SIGNAL_ORDER if e.switch is not None]
