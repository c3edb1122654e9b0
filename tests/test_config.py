"""conf/ is the source of truth: the committed params.yaml must be its current composition.

The checks compose the *committed* conf/ and compare it with the *committed* params.yaml, in a temporary copy of
the commit, so that a params.yaml left modified by `dvc exp run` (DVC's Hydra composition writes it) or by
`python -m pipeline.config compose +profile=ci` does not fail them. Outside a git checkout the working files
are compared.
"""

import subprocess
import tarfile
from io import BytesIO
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pipeline.config import REPO_ROOT, compose_config, config_hash


@pytest.fixture(scope="module")
def committed(tmp_path_factory) -> Path:
    """A folder with the committed ``conf/`` and ``params.yaml`` (the working ones outside git)."""
    done = subprocess.run(["git", "-C", str(REPO_ROOT), "archive", "--format=tar", "HEAD", "conf", "params.yaml"],
                          capture_output=True)
    if done.returncode != 0:
        return REPO_ROOT
    target = tmp_path_factory.mktemp("committed")
    with tarfile.open(fileobj=BytesIO(done.stdout)) as archive:
        archive.extractall(target, filter="data")
    return target


def test_params_yaml_is_the_composition_of_conf(committed):
    composed = OmegaConf.to_container(compose_config(config_dir=committed / "conf"), resolve=True)
    params = OmegaConf.to_container(OmegaConf.load(committed / "params.yaml"), resolve=True)
    assert params == composed, (
        "the committed params.yaml is stale: run `python -m pipeline.config compose` and commit params.yaml"
    )


def test_dvc_composition_matches_ours(committed, tmp_path):
    """DVC's own Hydra composition (used by `dvc exp run`) writes the same file as our compose command."""
    from dvc.utils.hydra import compose_and_dump

    conf = str(committed / "conf")
    out = tmp_path / "params.yaml"
    compose_and_dump(out, conf, None, "config", conf, [])
    assert OmegaConf.to_container(OmegaConf.load(out)) == OmegaConf.to_container(
        OmegaConf.load(committed / "params.yaml"))


def test_config_hash_is_stable_and_sensitive():
    a = {"x": 1, "y": [1, 2]}
    assert config_hash(a) == config_hash({"y": [1, 2], "x": 1})
    assert config_hash(a) != config_hash({"x": 2, "y": [1, 2]})


def test_composition_is_kept_per_folder_content_and_handed_out_as_copies(tmp_path):
    """A repeated composition is an equal, independent copy; an edit of a file of the folder composes anew."""
    import shutil

    conf = tmp_path / "conf"
    shutil.copytree(REPO_ROOT / "conf", conf)
    first = compose_config(["seed=3"], config_dir=conf)
    again = compose_config(["seed=3"], config_dir=conf)
    assert OmegaConf.to_container(again) == OmegaConf.to_container(first) and again is not first
    assert OmegaConf.get_type(again.train) is OmegaConf.get_type(first.train)
    again.seed = 7                                                       # a caller's change stays its own
    assert compose_config(["seed=3"], config_dir=conf).seed == 3
    assert compose_config(config_dir=conf).flow.airspeed_ms == 30.0
    flow = conf / "flow" / "windtunnel.yaml"
    flow.write_text(flow.read_text().replace("airspeed_ms: 30.0", "airspeed_ms: 40.0", 1))
    assert compose_config(config_dir=conf).flow.airspeed_ms == 40.0


def test_profile_of_names_the_composition_and_the_keys_changed_on_top():
    from pipeline.config import profile_of

    plain = lambda overrides: OmegaConf.to_container(compose_config(overrides), resolve=True)  # noqa: E731
    assert profile_of(plain([])) == ("default", [])
    assert profile_of(plain(["+profile=ci"])) == ("ci", [])
    assert profile_of(plain(["+profile=ci", "seed=3"])) == ("ci", ["seed"])


def test_a_recipe_per_actuator_set_is_merged_for_that_set_only_and_checked_where_it_is_written():
    from pipeline.config import config_for_actuator_set
    from pipeline.io.errors import ConfigError

    cfg = compose_config(["+train.by_set.flaps34.sac.episodes=7", "+train.by_set.flaps34.command_filter.kind=notch"])
    own = config_for_actuator_set(cfg, "flaps34")
    assert own.train.sac.episodes == 7 and own.train.command_filter.kind == "notch"
    assert own.train.by_set.flaps34.sac.episodes == 7                      # kept: provenance hashes see it
    other = config_for_actuator_set(cfg, "flaps234")
    assert other is cfg
    for override, key in (("+train.by_set.flaps34.sac.episodez=7", "train.by_set.flaps34.sac.episodez"),
                          ("+train.by_set.flaps34.sac.episodes=-1", "train.by_set.flaps34.sac.episodes")):
        with pytest.raises(ConfigError) as raised:
            config_for_actuator_set(compose_config([override]), "flaps34")
        assert raised.value.source == key
    with pytest.raises(ConfigError, match="train.by_set.flap9"):
        compose_config(["+train.by_set.flap9.sac.episodes=7"])
