"""No silent profile mix-ups: the ASE models record the config they were made with, and the stages that read them
(train, verify, a sweep job) name the first key where params.yaml differs."""

from __future__ import annotations

import json

import pytest

from pipeline.config import compose_config
from pipeline.io.ase_model import save_ase_model
from pipeline.io.errors import InputError
from pipeline.io.provenance import CONFIG_ATTR, check_made_with, differences
from pipeline.model.toy import toy_ase_model
from pipeline.settings.model import models_made_with


def test_differences_name_dotted_keys_both_ways():
    found = list(differences({"a": {"b": 1, "c": 2}, "x": 1}, {"a": {"b": 1, "c": 3, "d": 4}, "x": 1}))
    assert found == [("a.c", 2, 3), ("a.d", None, 4)]
    check_made_with("f.nc", json.dumps({"a": 1}), {"a": 1})           # the same config passes
    check_made_with("f.nc", None, {"a": 1})                            # a file from before the check passes


def test_models_of_the_tiny_profile_are_refused_under_the_full_profile(tmp_path):
    from pipeline.control.train import checked_model

    tiny, full = compose_config(["+profile=ci"]), compose_config()
    model = toy_ase_model()
    model.attrs[CONFIG_ATTR] = json.dumps(models_made_with(tiny))
    path = tmp_path / "ase_30ms.nc"
    save_ase_model(model, path)
    assert checked_model(path, tiny).n_states == model.n_states
    with pytest.raises(InputError) as refused:
        checked_model(path, full)
    message = str(refused.value)
    assert message.startswith(f"{path}: field 'model.frequency_response.n_points': expected the value of "
                              "params.yaml, 800, found 200")
    assert "found 200: the file was made by another composed config (and" in message
    assert "compose the profile" in refused.value.hint


def test_the_wing_counts_only_where_the_demonstrator_built_the_matrices():
    own = compose_config(["model.source=file", "paths.raw_matrices=data/raw/mywing.mat"])
    assert set(models_made_with(compose_config())) == {"model", "wing"}
    assert set(models_made_with(own)) == {"model"}
