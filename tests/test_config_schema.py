"""The typed config schema: bad keys, types and values fail at composition and at stage load, naming the key."""

import copy
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from pipeline import settings
from pipeline.config import CONF_DIR, PARAMS_FILE, REPO_ROOT, compose_config, load_params, load_settings
from pipeline.io.errors import ConfigError

# (override, key named in the error, words of the message). Issue 14 item 7 first: composed by Hydra.
COMPOSE_CASES = [
    ("model.dt_s=fast", "model.dt_s", "Float"),
    ("train.sac.learning_rate=abc", "train.sac.learning_rate", "Float"),
    ("train.max_deflection_deg=big", "train.max_deflection_deg", "Float"),
    ("flow.airspeed_ms=fast", "flow.airspeed_ms", "Float"),
    ("flow.airspeeds_ms=[40.0,50.0]", "flow.airspeeds_ms", "design airspeed"),
    ("flow.airspeed_ms=0", "flow.airspeed_ms", "> 0"),
    ("flow.airspeeds_ms=[-30.0,30.0]", "flow.airspeeds_ms[0]", "> 0"),
    ("+train.sac.learning_rat=1e-3", "train.sac.learning_rat", "did you mean train.sac.learning_rate"),
    ("train.airspeed_ms=-30", "train.airspeed_ms", "use flow.airspeed_ms"),
    ("+windtunnel.airspeed_ms=40", "windtunnel.airspeed_ms", "use flow.airspeed_ms"),
    ("+train.selection.gates.margin_db=6", "train.selection.gates.margin_db", "a key of the schema"),   # deep
]
# The same checks on a composed config changed in place (no Hydra call: fast).
VALUE_CASES = [
    ("train.sac.episodes=1.5", "train.sac.episodes", "Integer"),
    ("train.policy_selection=best", "train.policy_selection", "last_stable"),
    ("train.actuator_set=flaps9", "train.actuator_set", "train.actuator_sets"),
    ("train.sac.ent_coef=hot", "train.sac.ent_coef", "auto"),
    ("train.robust.airspeeds_ms=[30.0,60.0]", "train.robust.airspeeds_ms", "assembled model"),
    ("verify.nominal_set=flaps9", "verify.nominal_set", "verify.actuator_sets"),
    ("verify.harmonic.frequencies_hz=[]", "verify.harmonic.frequencies_hz", "non-empty"),
    ("gust.chirp.f1_hz=0.05", "gust.chirp.f1_hz", "above f0_hz"),
    ("windtunnel.daq.sample_rate_hz=300", "windtunnel.daq.sample_rate_hz", "divides the plant rate"),
    ("windtunnel.sequential.phases=[[1.0,none],[5.0,flap4]]", "windtunnel.sequential.phases", "from 0"),
    ("model.sensor_filter.cutoff_hz=600", "model.sensor_filter.cutoff_hz", "Nyquist"),
    ("identify.deflection_sensor=sonar", "identify.deflection_sensor", "laser"),
    ("wing.structure.n_modes=0", "wing.structure.n_modes", "> 0"),
    ("controllers.one_minus_cos_plot_gradient_m=3.0", "controllers.one_minus_cos_plot_gradient_m", "gradients_m"),
    ("train.sac.learning_rat=1e-3", "train.sac.learning_rat", "unknown key"),
    ("train.plant.lag=2", "train.plant.lag", "true or false"),       # OmegaConf's bool would read it as true
    ("model.stability.airspeed_step_ms=0.001", "model.stability.airspeed_step_ms", "at most 10000 airspeeds"),
    ("model.stability.damping_tolerance=0.2", "model.stability.damping_tolerance", "< 0.1"),
    ("model.rfa.lag_poles=[0.1,-0.2]", "model.rfa.lag_poles[1]", "> 0"),
    # the wing's geometry (was checked by wing_from_config only when the demonstrator ran)
    ("wing.structure.n_elements=1", "wing.structure.n_elements", ">= 2"),
    ("wing.structure.n_modes=145", "wing.structure.n_modes", "at most 6 n_elements = 144"),
    ("wing.aero.reduced_frequencies=[0.0,0.1]", "wing.aero.reduced_frequencies", "at least three"),
    ("wing.aero.reduced_frequencies=[0.1,0.2,0.4]", "wing.aero.reduced_frequencies", "the first 0"),
    ("wing.stations.chord_m=[0.45,0.3]", "wing.stations.chord_m", "one per station"),
    ("wing.stations.y_m=[0.1,0.875,1.75]", "wing.stations.y_m", "at the root"),
    ("wing.flaps=[{name: flap1, y_start_m: 0.7, y_end_m: 0.6, chord_fraction: 0.25}]", "wing.flaps[0].y_end_m",
     "greater than y_start_m"),
    ("wing.flaps=[{name: flap1, y_start_m: 0.7, y_end_m: 0.95, chord_fraction: 0.7}]",
     "wing.flaps[0].chord_fraction", "< 0.6"),
    ("wing.flaps=[{name: flap1, y_start_m: 0.7, y_end_m: 0.95, chord_fraction: 0.25}]", "wing.flaps",
     "the four flaps"),
    ("wing.sensors=[{name: 1a, y_m: 2.0, chord_position: 0.15}]", "wing.sensors[0].y_m", "span position"),
    ("wing.non_structural_masses=[{y_m: 1.8, chord_position: 0.7, mass_kg: 0.1}]",
     "wing.non_structural_masses[0].y_m", "span position"),
    ("paths.raw_matrices=''", "paths.raw_matrices", "not empty"),    # was checked by model.inputs only
    # what control.training checked and the schema lacked
    ("train.sac.initial_std=6.0", "train.sac.initial_std", "<= 5"),
    ("train.sac.initial_mean_scale=1.5", "train.sac.initial_mean_scale", "<= 1"),
    # (the default recipe trains on the identified chain: the scatter needs the linear plant to be an error)
    ("train.plant.actuators=linear && train.plant.dead_time_at_sensors=false && "
     "train.plant.scatter.loop_gain_db=[-2.0,4.0]", "train.plant.scatter",
     "actuators: linear"),
    ("train.plant.scatter.noise_scale=[0.5,2.0]", "train.plant.scatter.noise_scale", "sensor_noise is true"),
]


def _edited(params: dict, override: str) -> dict:
    """``params`` with ``key=value`` edits (several joined by `` && ``) applied."""
    for one in override.split(" && "):
        dotted, _, text = one.lstrip("+").partition("=")
        node = params
        *parents, leaf = dotted.split(".")
        for part in parents:
            node = node[part]
        node[leaf] = yaml.safe_load(text)
    return params


@pytest.fixture(scope="module")
def composed() -> dict:
    return OmegaConf.to_container(OmegaConf.load(PARAMS_FILE))


@pytest.mark.parametrize("override,key,words", COMPOSE_CASES, ids=[o for o, _, _ in COMPOSE_CASES])
def test_a_bad_override_fails_at_composition_naming_the_key(override, key, words):
    with pytest.raises(ConfigError) as err:
        compose_config([override])
    assert err.value.source == key
    assert words in str(err.value)


@pytest.mark.parametrize("override,key,words", VALUE_CASES, ids=[o for o, _, _ in VALUE_CASES])
def test_a_bad_value_fails_validation_naming_the_key(override, key, words, composed):
    with pytest.raises(ConfigError) as err:
        settings.validate(_edited(copy.deepcopy(composed), override))
    assert err.value.source == key
    assert words in str(err.value)


@pytest.mark.parametrize("override,key,words", COMPOSE_CASES[:7], ids=[o for o, _, _ in COMPOSE_CASES[:7]])
def test_the_same_values_fail_when_a_stage_loads_a_hand_edited_params_yaml(override, key, words, composed,
                                                                           tmp_path):
    """A params.yaml edited by hand (or composed by a tool that did not validate) fails at stage load."""
    path = tmp_path / "params.yaml"
    path.write_text(OmegaConf.to_yaml(_edited(copy.deepcopy(composed), override)))
    with pytest.raises(ConfigError) as err:
        load_params(path)
    assert err.value.source == key
    assert words in str(err.value)


def test_every_config_group_option_and_the_ci_profile_compose():
    for overrides in (["train=sac_fast"], ["+profile=ci", "wing=goland", "flow=goland"]):
        compose_config(overrides)


def test_stages_get_typed_settings():
    s = load_settings()
    assert isinstance(s, settings.RootConfig)
    assert isinstance(s.train, settings.TrainConfig) and s.train.sac.batch_size == 128
    assert s.flow.airspeed_ms in s.flow.airspeeds_ms
    cfg = load_params()
    with pytest.raises(Exception):
        cfg.train.sac.learning_rat   # a typo in code is an error, not None


@pytest.mark.parametrize("override,key,words", [
    ("train.observation.acceleration_scale_ms2=0", "train.observation.acceleration_scale_ms2", "> 0"),
    ("train.actuator_sets.flap4=[flap5]", "train.actuator_sets.flap4", "distinct flaps"),
    ("train.observation.sensors=[acc_9z]", "train.observation.sensors[0]", "acc_4a"),
    ("train.reward.w_flpa=1", "train.reward.w_flpa", "unknown key"),
    ("gust.chirp.f1_hz=0.05", "gust.chirp.f1_hz", "above f0_hz"),
])
def test_a_group_given_as_a_plain_mapping_gets_the_schemas_checks(override, key, words, composed):
    """settings.group: library code given an untyped group (not loaded through the schema) checks it as at load."""
    edited = _edited(copy.deepcopy(composed), override)
    group, schema = ("gust", settings.GustConfig) if key.startswith("gust") else ("train", settings.TrainConfig)
    with pytest.raises(ConfigError) as err:
        settings.group(OmegaConf.create(edited[group]), schema, group)
    assert err.value.source == key
    assert words in str(err.value)
    typed = settings.group(OmegaConf.create(composed["train"]), settings.TrainConfig, "train")
    assert isinstance(typed, settings.TrainConfig)
    assert settings.group(typed, settings.TrainConfig, "train") is typed
    assert isinstance(settings.group(load_params().train, settings.TrainConfig, "train"), settings.TrainConfig)


def test_the_training_task_checks_what_its_arguments_decide():
    """task_for (make_task): the actuator set it is asked for, and the chirp below the Nyquist frequency of dt."""
    from pipeline.config import training_settings
    from pipeline.control.task import task_for

    cfg = load_params()
    with pytest.raises(ConfigError) as err:
        task_for(training_settings(cfg), 1e-3, "flaps9")
    assert err.value.source == "train.actuator_set"
    with pytest.raises(ConfigError) as err:
        task_for(training_settings(cfg), 0.5 / float(cfg.gust.chirp.f1_hz))
    assert err.value.source == "gust.chirp.f1_hz" and "Nyquist" in str(err.value)


def test_one_airspeed_source():
    """`-S flow.airspeed_ms=40` moves training, baselines and the tunnel together: no second airspeed key."""
    cfg = compose_config(["flow.airspeed_ms=40.0"])
    for group in ("train", "baselines", "windtunnel", "compare"):
        assert "airspeed_ms" not in cfg[group], group
    text = "\n".join(p.read_text() for p in (REPO_ROOT / "pipeline").rglob("*.py"))
    for removed in ("train.airspeed_ms", "windtunnel.airspeed_ms", "design_airspeed_ms\"]"):
        assert f"cfg.{removed}" not in text and f"[\"{removed}" not in text, removed


def test_dvc_composition_uses_the_schema_through_the_configured_plugin_path(tmp_path):
    """`dvc exp run` composes with DVC's own Hydra call in a fresh process: the plugin registers the schema."""
    import configparser

    dvc_config = configparser.ConfigParser()
    dvc_config.read(REPO_ROOT / ".dvc" / "config")
    plugins = REPO_ROOT / dvc_config["hydra"]["plugins_path"].strip()
    script = ("import sys\nfrom dvc.utils.hydra import compose_and_dump\n"
              "compose_and_dump(sys.argv[1], sys.argv[2], None, 'config', sys.argv[3], sys.argv[4:])\n")
    good = subprocess.run([sys.executable, "-c", script, str(tmp_path / "p.yaml"), str(CONF_DIR), str(plugins)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert good.returncode == 0, good.stderr
    assert OmegaConf.load(tmp_path / "p.yaml") == OmegaConf.load(PARAMS_FILE)
    bad = subprocess.run([sys.executable, "-c", script, str(tmp_path / "q.yaml"), str(CONF_DIR), str(plugins),
                          "train.sac.learning_rat=1e-3"], capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode != 0 and "learning_rat" in bad.stderr
    assert not Path(tmp_path / "q.yaml").exists()


def test_typed_settings_hash_like_the_config_they_came_from():
    """Provenance hashes do not change when a stage passes typed settings instead of the DictConfig."""
    from pipeline.config import config_hash

    cfg, s = load_params(), load_settings()
    assert config_hash({"actuators": s.actuators, "rig": s.rig}) == config_hash({"actuators": cfg.actuators,
                                                                                "rig": cfg.rig})
    assert config_hash(s.identify) == config_hash(cfg.identify)
