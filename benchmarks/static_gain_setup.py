"""The nominal static gain and the verify stage's plant, as the gate benchmarks use them.

``benchmarks/bench_gates.py`` (wall time of the gate quantities) and ``benchmarks/static_gain_gates.py`` (the
quantities of a scaled gain) both start from the H2-optimal static output feedback of the reward objective (the
``static_gain`` baseline ``nominal``, designed at 30/40/50 m/s for flap4) and the identified verification plant
(actuators, sensor delay and noise) on the models of a finished ``dvc repro``.
"""

from __future__ import annotations

from dataclasses import dataclass

from pipeline.config import REPO_ROOT, compose_config
from pipeline.baselines.design import design_static_gains, settings_from_config
from pipeline.io.ase_model import load_ase_model, model_path
from pipeline.model.responses import reference_frequency
from pipeline.sim.controllers import StaticGainController
from pipeline.settings import ActuatorsConfig, VerifyConfig, group
from pipeline.sim.implementation import build_verification_plant


@dataclass(frozen=True)
class StaticGainSetup:
    cfg: object                      # the composed config (the static-gain variant overridden)
    models: dict                     # airspeed [m/s] -> ASE model
    plant: object                    # the verify stage's implementation-aware plant
    gain: StaticGainController       # the nominal flap4 static gain

    def scaled(self, factor: float) -> StaticGainController:
        """The nominal gain times ``factor`` (same observations, commands, sample time and limit)."""
        K = self.gain
        return StaticGainController(factor * K.gain, K.observation_names, K.command_names, K.dt, K.command_limit)


def nominal_static_gain_setup(overrides: list[str] = ()) -> StaticGainSetup:
    """The setup on the default config, with Hydra ``overrides`` (``["+profile=ci"]``: the benchmarks' smoke
    runs, on the models of a tiny-profile ``dvc repro``)."""
    cfg = compose_config(["baselines.static_gain.variants={nominal: {design_airspeeds_ms: [30.0, 40.0, 50.0], "
                          "input_gain_factors: [1.0]}}", *overrides])
    models = {float(u): load_ase_model(model_path(REPO_ROOT / cfg.paths.models, float(u)))
              for u in cfg.flow.airspeeds_ms}
    plant = build_verification_plant(group(cfg.verify, VerifyConfig, "verify"),
                                     group(cfg.actuators, ActuatorsConfig, "actuators"), int(cfg.seed),
                                     REPO_ROOT / cfg.paths.actuators / str(cfg.verify.identified_file))
    nominal = float(cfg.flow.airspeed_ms)
    reference_hz = reference_frequency(models[nominal], cfg.gust.reference_frequency_hz,
                                       cfg.gust.reference_frequency_resolution_hz)
    settings = settings_from_config(cfg.baselines, cfg.gust, nominal, reference_hz)
    design = next(b for b in design_static_gains(settings, models) if b.actuator_set == "flap4")
    return StaticGainSetup(cfg, models, plant, design.controller)
