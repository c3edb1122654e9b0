"""The root schema: one typed node per config group of ``conf/config.yaml``, plus the cross-group checks."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from pipeline.io.errors import ConfigError
from pipeline.settings.actuators import ActuatorsConfig, IdentifyConfig, RigConfig
from pipeline.settings.comparison import BaselinesConfig, ControllersConfig
from pipeline.settings.fields import non_negative, value
from pipeline.settings.flow import FlowConfig, GustConfig
from pipeline.settings.model import ModelConfig
from pipeline.settings.report import ReportConfig
from pipeline.settings.train import TrainConfig
from pipeline.settings.verify import VerifyConfig
from pipeline.settings.windtunnel import CompareConfig, WindtunnelConfig
from pipeline.settings.wing import WingConfig


@dataclass(frozen=True)
class RunContext:
    """What a stage's MLflow runs record of the composed config (:func:`pipeline.config.run_context` builds it
    once, in the stage module; :mod:`pipeline.control.tracking` takes it): the ``mlflow`` group, the local
    artifact folder ``train.mlflow_artifacts`` (relative to the project root), the hash of the config less
    ``paths`` and ``mlflow`` (:func:`pipeline.config.run_config_hash`) and the run's ``seed`` (None: none)."""

    mlflow: MlflowConfig
    artifacts_dir: str
    config_hash: str
    seed: int | None = None


@dataclass(frozen=True)
class TrainingSettings:
    """What a training reads of the composed config, as typed groups (:func:`pipeline.config.training_settings`
    builds it once, in the stage module; :func:`pipeline.control.training.train_policies` takes it).

    ``train`` (with the actuator set's recipe ``train.by_set`` already applied by the caller where it wants
    one), ``gust`` (the chirp, the reference frequency), ``flow`` (airspeeds), ``verify`` and ``actuators``
    (the verification plant of the checkpoint gates and the training plant's chain), the run's ``seed``, and
    ``gate_identified_path``: the identify stage's file the default gate plant reads
    (``<paths.actuators>/<verify.identified_file>``)."""

    train: TrainConfig
    gust: GustConfig
    flow: FlowConfig
    verify: VerifyConfig
    actuators: ActuatorsConfig
    seed: int
    gate_identified_path: str


@dataclass
class PathsConfig:
    demonstrator_matrices: str = value(doc="the demonstrator stage's only output")
    raw_matrices: str = value(doc="the matrices the model stages read")
    models: str = value()
    rig: str = value()
    actuators: str = value()
    policies: str = value()
    verify: str = value()
    baselines: str = value(doc="the baselines stage's controller files and tables")
    campaign: str = value()
    compare: str = value()
    report: str = value()
    metrics: str = value()
    plots: str = value()

    def check(self, path: str) -> None:
        for f in dataclasses.fields(self):
            if not getattr(self, f.name):
                raise ConfigError(f"{path}.{f.name}", f.name, "a path (not empty)", repr(getattr(self, f.name)))


@dataclass
class MlflowConfig:
    tracking_uri: str = value()
    experiment: str = value()
    server_timeout_s: float = value(gt=0, le=600, default=30.0,
                                    doc="seconds a tracking server (http/https URI) has to answer before the stage "
                                        "stops; also the timeout of each of MLflow's own requests to it")
    on_unreachable: str = value(choices=("fail", "local"), default="fail",
                                doc="a tracking server that does not answer: 'fail' stops the stage (one line "
                                    "naming the URI, outputs left as they were); 'local' logs to the local store "
                                    "sqlite:///mlflow.db of the project instead, with a warning")


@dataclass
class RootConfig:
    """The composed configuration (``params.yaml``)."""

    wing: WingConfig = field(default_factory=WingConfig)
    flow: FlowConfig = field(default_factory=FlowConfig)
    gust: GustConfig = field(default_factory=GustConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    actuators: ActuatorsConfig = field(default_factory=ActuatorsConfig)
    rig: RigConfig = field(default_factory=RigConfig)
    identify: IdentifyConfig = field(default_factory=IdentifyConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    verify: VerifyConfig = field(default_factory=VerifyConfig)
    windtunnel: WindtunnelConfig = field(default_factory=WindtunnelConfig)
    compare: CompareConfig = field(default_factory=CompareConfig)
    baselines: BaselinesConfig = field(default_factory=BaselinesConfig)
    controllers: ControllersConfig = field(default_factory=ControllersConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    seed: int = non_negative()
    paths: PathsConfig = field(default_factory=PathsConfig)
    mlflow: MlflowConfig = field(default_factory=MlflowConfig)

    def check(self, path: str = "") -> None:
        """Checks across groups (each group checked its own fields before)."""
        speeds = [float(u) for u in self.flow.airspeeds_ms]

        def among_models(key: str, values) -> None:
            missing = [float(v) for v in values if float(v) not in speeds]
            if missing:
                raise ConfigError(key, key.rsplit(".", 1)[-1],
                                  f"airspeeds with an assembled model (flow.airspeeds_ms {speeds})", str(missing))

        among_models("train.robust.airspeeds_ms", self.train.robust.airspeeds_ms)
        among_models("baselines.check_airspeeds_ms", self.baselines.check_airspeeds_ms)
        if float(self.flow.airspeed_ms) not in [float(v) for v in self.baselines.check_airspeeds_ms]:
            raise ConfigError("baselines.check_airspeeds_ms", "check_airspeeds_ms",
                              f"a list with the design airspeed flow.airspeed_ms = {self.flow.airspeed_ms:g}",
                              str(list(self.baselines.check_airspeeds_ms)))
        from pipeline.settings.train import MAX_ENV_STEPS_PER_S, MAX_TRAINING_DAYS

        steps = float(self.train.sac.episodes) * float(self.train.episode_s) / float(self.model.dt_s)
        if steps / MAX_ENV_STEPS_PER_S > MAX_TRAINING_DAYS * 86400.0:
            raise ConfigError("train.sac.episodes", "episodes",
                              f"a budget one seed can train in {MAX_TRAINING_DAYS:g} days even at "
                              f"{MAX_ENV_STEPS_PER_S:.2g} env steps/s (train.episode_s = {self.train.episode_s:g} s "
                              f"per episode, model.dt_s = {self.model.dt_s:g} s)",
                              f"{self.train.sac.episodes:g} episodes = {steps:.3g} env steps")
        if self.train.episode_s < self.gust.chirp.sweep_s:
            raise ConfigError("train.episode_s", "episode_s",
                              f">= the chirp sweep gust.chirp.sweep_s = {self.gust.chirp.sweep_s:g} s",
                              repr(self.train.episode_s))
        for name, variant in self.baselines.static_gain.variants.items():
            among_models(f"baselines.static_gain.variants.{name}.design_airspeeds_ms", variant.design_airspeeds_ms)
        flaps = list(self.actuators.flaps)
        for name, set_flaps in self.train.actuator_sets.items():
            unknown = [f for f in set_flaps if f not in flaps]
            if unknown:
                raise ConfigError(f"train.actuator_sets.{name}", name, f"flaps of actuators.flaps {flaps}",
                                  str(unknown))
        sets = sorted(self.train.actuator_sets)
        for key, names in (("verify.actuator_sets", self.verify.actuator_sets),
                           ("verify.sequential.order", self.verify.sequential.order),
                           ("controllers.sac_sets", self.controllers.sac_sets)):
            unknown = [n for n in names if n not in self.train.actuator_sets]
            if unknown:
                raise ConfigError(key, key.rsplit(".", 1)[-1], f"actuator sets of train.actuator_sets {sets}",
                                  str(unknown))
        wt_labels = [self.windtunnel.sweep.controller] + [
            str(p[1]) for phases in (self.windtunnel.sequential.phases, self.windtunnel.rate_limit.phases)
            for p in phases]
        unknown = sorted({n for n in wt_labels if n != "none" and n not in self.train.actuator_sets})
        if unknown:
            raise ConfigError("windtunnel", "controller", f"'none' or actuator sets of train.actuator_sets {sets}",
                              str(unknown))
        gradients = [float(h) for h in self.gust.one_minus_cos.gradients_m]
        if float(self.controllers.one_minus_cos_plot_gradient_m) not in gradients:
            raise ConfigError("controllers.one_minus_cos_plot_gradient_m", "one_minus_cos_plot_gradient_m",
                              f"one of gust.one_minus_cos.gradients_m {gradients}",
                              repr(self.controllers.one_minus_cos_plot_gradient_m))
        scatter = self.train.plant.scatter
        if (self.train.plant.sensor_noise and [float(v) for v in scatter.noise_scale] != [1.0, 1.0]
                and float(self.actuators.sensor_noise_ms2) == 0.0):
            raise ConfigError("train.plant.scatter.noise_scale", "noise_scale",
                              "[1.0, 1.0] unless there is sensor noise (actuators.sensor_noise_ms2 > 0)",
                              "a noise scale without sensor noise")
        plant_rate = 1.0 / float(self.model.dt_s)
        ratio = plant_rate / float(self.windtunnel.daq.sample_rate_hz)
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError("windtunnel.daq.sample_rate_hz", "sample_rate_hz",
                              f"a rate that divides the plant rate 1 / model.dt_s = {plant_rate:g} Hz",
                              repr(self.windtunnel.daq.sample_rate_hz))
