"""Stage contracts DVC can trust (DESIGN.md section 3): complete code deps, no import cycle between sub-packages
nor between the modules of one, wall times outside the DVC metrics, outputs kept by DVC until the stage replaces
them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from pipeline.tools import stage_deps
from pipeline.tools.stage_deps import (covered, import_closure, import_cycles, load_dvc_yaml, missing_deps,
                                       module_cycles, stage_definitions)

REPO = Path(__file__).resolve().parents[1]
DVC = yaml.safe_load((REPO / "dvc.yaml").read_text())


def test_every_stage_import_closure_is_covered_by_its_deps():
    missing = missing_deps(load_dvc_yaml(REPO / "dvc.yaml"))
    assert not missing, ("an edit to these files would not rerun the stage; run "
                         f"`python -m pipeline.tools.stage_deps --write`: {missing}")


def test_the_closure_follows_every_kind_of_import(tmp_path):
    """Function-level, relative and ``from package import module`` imports, module names in strings (a registry
    of importlib targets), sibling files named in strings (loaded by path) and the packages' ``__init__``
    files; modules never imported stay out."""
    files = {
        "pipeline/__init__.py": "",
        "pipeline/a/__init__.py": "",
        "pipeline/a/stage.py": "from pipeline.a import helper\n\ndef main():\n    from .lazy import f\n",
        "pipeline/a/helper.py": "import pipeline.b.deep\n",
        "pipeline/a/lazy.py": "KINDS = {'x': 'pipeline.c.plugin'}\nMODEL_CODE = 'loaded_by_path.py'\n",
        "pipeline/a/loaded_by_path.py": "",
        "pipeline/a/unused.py": "",
        "pipeline/b/__init__.py": "",
        "pipeline/b/deep.py": "from ..a.helper import something\n",
        "pipeline/c/__init__.py": "",
        "pipeline/c/plugin.py": "",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    closure = {str(p) for p in import_closure("pipeline.a.stage", tmp_path)}
    assert closure == set(files) - {"pipeline/a/unused.py"}
    assert covered(Path("pipeline/b/deep.py"), ["data/x", "pipeline/b"])
    assert not covered(Path("pipeline/b/deep.py"), ["pipeline/bb", "pipeline/b/deep"])


def test_the_deps_tool_finds_a_missing_file_and_writes_it(tmp_path):
    dvc_yaml = tmp_path / "dvc.yaml"
    lines = (REPO / "dvc.yaml").read_text().splitlines(keepends=True)
    start = lines.index("  assemble:\n")
    drop = next(i for i in range(start, len(lines)) if lines[i].strip() == "- pipeline/model/rfa.py")
    dvc_yaml.write_text("".join(lines[:drop] + lines[drop + 1:]))
    assert missing_deps(load_dvc_yaml(dvc_yaml)) == {"assemble": ["pipeline/model/rfa.py"]}
    assert stage_deps.write_deps(dvc_yaml) and not missing_deps(load_dvc_yaml(dvc_yaml))
    assert yaml.safe_load(dvc_yaml.read_text()) == DVC   # --write restores exactly the committed deps


def test_no_import_cycle_between_subpackages():
    cycles = import_cycles()
    assert not cycles, "\n".join(line for group in cycles for line in stage_deps.cycle_edges(group))


def test_the_cycle_finder_sees_function_level_imports(tmp_path):
    files = {"pipeline/__init__.py": "", "pipeline/x/__init__.py": "", "pipeline/y/__init__.py": "",
             "pipeline/z/__init__.py": "",
             "pipeline/x/m.py": "from pipeline.y import n\n",
             "pipeline/y/n.py": "def f():\n    import pipeline.x.m\n",
             "pipeline/z/o.py": "from pipeline.x import m\n"}
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    assert import_cycles(tmp_path) == [["x", "y"]]


def test_no_import_cycle_between_modules_of_one_subpackage():
    """No circle of imports among the modules of any one sub-package (``pipeline.sim``, ``pipeline.control``
    with its ``baselines``, ...; a package's ``__init__`` counts as a module of it).

    Every import counts, as for the stage deps (:func:`pipeline.tools.stage_deps.imported_modules`): module
    level, **function level included** (a lazy import still runs the other module, and a circle closed by one
    is a circle: a newcomer cannot read either module first), and module names in strings (an importlib
    registry). A lazy import that goes down the layering is fine; one that comes back up is the cycle this
    fails on. ``python -m pipeline.tools.stage_deps --cycles`` lists the imports of a circle."""
    cycles = module_cycles()
    assert not cycles, "\n".join(line for group in cycles for line in stage_deps.module_cycle_edges(group))


def test_the_module_cycle_finder_sees_function_level_and_registry_imports(tmp_path):
    files = {"pipeline/__init__.py": "", "pipeline/x/__init__.py": "", "pipeline/y/__init__.py": "",
             "pipeline/x/a.py": "from pipeline.x import b\n",
             "pipeline/x/b.py": "def f():\n    from pipeline.x.a import g\n",          # closed inside a function
             "pipeline/x/c.py": "KINDS = {'k': 'pipeline.x.d'}\n",                         # an importlib registry
             "pipeline/x/d.py": "from pipeline.x.c import KINDS\n",
             "pipeline/x/e.py": "from pipeline.x import a\n",                              # above the circle: fine
             "pipeline/y/f.py": "def f():\n    from pipeline.x import e\n",                 # another sub-package
             "pipeline/y/g.py": "from pipeline.y import f\n"}
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    assert module_cycles(tmp_path) == [["pipeline.x.a", "pipeline.x.b"], ["pipeline.x.c", "pipeline.x.d"]]
    assert stage_deps.module_cycle_edges(["pipeline.x.a", "pipeline.x.b"], tmp_path) == [
        "pipeline.x.a -> pipeline.x.b", "pipeline.x.b -> pipeline.x.a"]


def _outputs(stage: dict) -> dict[str, dict]:
    out = {}
    for kind in ("outs", "metrics", "plots"):
        for entry in stage.get(kind) or []:
            path, flags = (next(iter(entry.items())) if isinstance(entry, dict) else (entry, {}))
            out[str(path)] = {"kind": kind, **(flags or {})}
    return out


def test_timings_are_no_dvc_output_and_no_output_turns_the_run_cache_off():
    """DVC saves a stage to its run-cache only when no output is ``persist`` and no plain output is
    ``cache: false`` (dvc/stage/__init__.py: Stage.run, dvc/stage/cache.py: _can_hash): the wall times are
    therefore no DVC output at all (the runner writes them, the report reads them), and the previous generation
    survives a failure through the runner (restore_previous_outputs), not through ``persist``."""
    for name, stage in stage_definitions(DVC).items():
        outputs = _outputs(stage)
        assert not [p for p in outputs if p.startswith("metrics/timings/")], name
        for path, flags in outputs.items():
            assert not flags.get("persist"), (name, path)
            assert flags["kind"] != "outs" or flags.get("cache", True) is True, (name, path)
        for dep in stage.get("deps") or []:
            assert not (str(dep).startswith("metrics/timings/") and name != "report"), (name, dep)


def _keys(node, prefix=""):
    if isinstance(node, dict):
        for key, value in node.items():
            yield f"{prefix}{key}"
            yield from _keys(value, f"{prefix}{key}.")


WALL_TIME_MARKERS = ("wall", "elapsed", "_us", "latency", "duration_s_measured")


def test_no_metrics_file_holds_a_wall_time():
    """Timings change on every run: in a DVC metric they make `dvc metrics diff` print them and the stages that
    read metrics rerun. They live in metrics/timings/ (docs/stage_contracts.md lists the keys that moved)."""
    declared = [p for stage in stage_definitions(DVC).values() for p, f in _outputs(stage).items()
                if f["kind"] == "metrics"]
    for path in declared:
        file = REPO / path.replace("${item}", "flap4")
        if file.exists():
            bad = [k for k in _keys(json.loads(file.read_text())) if any(m in k for m in WALL_TIME_MARKERS)]
            assert not bad, (path, bad)
