"""CONTRIBUTING.md cannot drift: every ``module:Name`` and every module it names exists, and the files its
recipes name are where it says."""

import importlib
import re

from pipeline.config import REPO_ROOT

TEXT = (REPO_ROOT / "CONTRIBUTING.md").read_text()


def test_every_symbol_named_in_the_recipes_exists():
    names = re.findall(r"`(pipeline(?:\.\w+)+):(\w+)`", TEXT)
    assert len(names) >= 10
    for module, symbol in names:
        assert hasattr(importlib.import_module(module), symbol), f"{module}:{symbol}"


def test_every_module_and_file_named_in_the_recipes_exists():
    modules = set(re.findall(r"`(pipeline(?:\.\w+)+)`", TEXT))
    assert len(modules) >= 5
    for module in modules:
        importlib.import_module(module)
    for path in re.findall(r"`((?:conf|docs)/[\w/.-]+)`", TEXT):
        assert (REPO_ROOT / path).exists(), path


def test_the_scenario_recipe_is_the_registry_the_stage_runs():
    """Recipe 1 says one SCENARIOS entry is all the stage needs: every entry has its file and figures, and the
    stage's file table is derived from the registry."""
    from pipeline.verification import verify

    assert verify.SCENARIO_FILES == {e.name: e.file for e in verify.SCENARIOS}
    assert all(e.file.endswith(".nc") and e.figures and callable(e.run) for e in verify.SCENARIOS)
