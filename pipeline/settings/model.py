"""Schema of ``conf/model`` (the ``assemble`` stage)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from pipeline.io.errors import ConfigError
from pipeline.settings.fields import flag, non_negative, positive, value


@dataclass
class RfaConfig:
    n_lags: int = non_negative("Roger lag terms per column")
    lag_poles: Optional[List[float]] = positive("explicit reduced lag roots; null: geometric over the k table")
    gust_groups: int = positive("panel groups along x with their own Pade delay")
    gust_n_lags: int = non_negative()
    gust_delay_tolerance: float = positive("largest error of each Pade delay over the k table")
    max_rel_error: float = value(gt=0, le=1, default=0.02,
                                 doc="largest relative RFA error over the k table (per column group); above it "
                                     "assemble stops naming the columns and k")


@dataclass
class SensorFilterConfig:
    order: int = positive("Butterworth order")
    cutoff_hz: float = positive("[Hz]")


@dataclass
class StabilityConfig:
    airspeed_min_ms: float = positive("[m/s]")
    airspeed_max_ms: float = positive("[m/s]")
    airspeed_step_ms: float = positive("[m/s]")
    damping_tolerance: float = value(ge=0, lt=0.1, default=1e-4, doc="a damping ratio: a root is unstable below "
                                     "-damping_tolerance (numerical neutral band)")

    def check(self, path: str) -> None:
        lo, hi, step = self.airspeed_min_ms, self.airspeed_max_ms, self.airspeed_step_ms
        if not lo < hi:
            raise ConfigError(f"{path}.airspeed_max_ms", "airspeed_max_ms", f"above airspeed_min_ms = {lo:g}",
                              repr(hi))
        if (hi - lo) / step > 10000:
            raise ConfigError(f"{path}.airspeed_step_ms", "airspeed_step_ms",
                              f"a step giving at most 10000 airspeeds over {lo:g}-{hi:g} m/s", repr(step))


@dataclass
class FrequencyResponseConfig:
    f_min_hz: float = non_negative("[Hz]")
    f_max_hz: float = positive("[Hz]")
    n_points: int = positive()


@dataclass
class SanityConfig:
    """Plausibility bounds of a wing model (pipeline/model/sanity.py): outside them the matrices do not describe
    a wing (a unit or exponent error), and assemble stops before anything is trained on them."""

    mode_hz: List[float] = positive("[min, max] of every wind-off natural frequency [Hz]", increasing=True)
    wrbm_p2p_nm: List[float] = positive("[min, max] open-loop peak-to-peak WRBM of the one-generator harmonic "
                                        "gust at the reference frequency, design airspeed [N m]", increasing=True)
    flap_authority_nm_per_rad: List[float] = positive("[min, max] |WRBM / flap command| of every flap at the "
                                                      "reference frequency, design airspeed [N m/rad]",
                                                      increasing=True)
    allow_unstable_design: Any = flag(False, "accept an unstable plant at the design airspeed (flutter "
                                             "suppression studies); otherwise assemble stops")

    def check(self, path: str) -> None:
        for name in ("mode_hz", "wrbm_p2p_nm", "flap_authority_nm_per_rad"):
            if len(getattr(self, name)) != 2:
                raise ConfigError(f"{path}.{name}", name, "[min, max]", repr(list(getattr(self, name))))


@dataclass
class ModelConfig:
    source: str = value(choices=("demonstrator", "file"), doc="where the raw matrices come from")
    demonstrator_runs: List[str] = value(doc="derived from source (dvc.yaml's foreach): do not set")
    runs_by_source: Dict[str, List[str]] = value()
    rfa: RfaConfig = field(default_factory=RfaConfig)
    dt_s: float = value(gt=0, le=0.1, doc="ZOH discretisation = controller sampling time [s]")
    actuator_time_constant_s: float = positive("[s]")
    sensor_filter: Optional[SensorFilterConfig] = None
    stability: StabilityConfig = field(default_factory=StabilityConfig)
    frequency_response: FrequencyResponseConfig = field(default_factory=FrequencyResponseConfig)
    sanity: SanityConfig = field(default_factory=SanityConfig)

    def check(self, path: str) -> None:
        nyquist = 0.5 / self.dt_s
        if self.sensor_filter is not None and not self.sensor_filter.cutoff_hz < nyquist:
            raise ConfigError(f"{path}.sensor_filter.cutoff_hz", "cutoff_hz",
                              f"a frequency below the Nyquist frequency {nyquist:g} Hz",
                              repr(self.sensor_filter.cutoff_hz))


def models_made_with(cfg) -> dict:
    """The config groups an ASE model depends on, as plain containers: ``model``, and ``wing`` when the
    demonstrator built the raw matrices (``model.source``); the assemble stage records them in each model file,
    the stages that read the models check them against their own (:mod:`pipeline.io.provenance`)."""
    from omegaconf import OmegaConf

    def plain(node):
        import dataclasses

        if OmegaConf.is_config(node):
            return OmegaConf.to_container(node, resolve=True)
        return dataclasses.asdict(node) if dataclasses.is_dataclass(node) else node

    groups = {"model": plain(cfg.model)}
    if str(cfg.model.source) == "demonstrator":
        groups["wing"] = plain(cfg.wing)
    return groups

