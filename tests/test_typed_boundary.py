"""Typed values from the stage boundary down (issue 22): only the boundary modules handle the composed config;
every other function of ``pipeline/`` takes typed values (the dataclasses of :mod:`pipeline.settings`, or plain
numbers, paths and arrays) as explicit arguments.

The boundary, found from the source (so that it cannot drift from what runs):

- the **stage modules**: the module each ``dvc.yaml`` stage's ``cmd`` runs (``python -m <module>``; for a package
  its ``__main__.py``, and the module that ``__main__.py`` imports its ``main`` from, e.g.
  ``pipeline/comparison/stage.py``), and every other command-line entry point built the same way -- a module
  whose ``main`` runs its body through :func:`pipeline.io.stage.stage_main` (``pipeline/model/flutter.py``) or
  that is a Hydra application (a ``@hydra.main`` function: ``pipeline/sweep.py``);
- the **config boundary itself**: :mod:`pipeline.config` (composes and loads ``params.yaml``) and
  :mod:`pipeline.settings` (the typed schema: the one place that turns the raw config into dataclasses).

A function anywhere else fails the test if one of its parameters (positional, keyword-only, ``*args`` or
``**kwargs``; lambdas and nested functions included) is named ``cfg`` or starts with ``cfg_`` or ends in ``_cfg`` without an
annotation, is an unannotated ``config``/``conf``, or is annotated with a raw or root config type
(``DictConfig``, ``ListConfig``, anything from ``omegaconf``, ``RootConfig``, ``Any`` on a config name).
:data:`ALLOWED` lists the functions still left, by name: it may only shrink (an entry that no longer offends
fails too, so a converted function leaves the list in the same commit).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

from pipeline.tools.stage_deps import entry_module, load_dvc_yaml, module_file, stage_definitions

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "pipeline"

#: The config boundary (see the module docstring): modules whose job is the raw config.
CONFIG_BOUNDARY = ("pipeline.config", "pipeline.settings")

#: Functions outside the boundary that still take the raw config, ``module:qualified name`` -> why they are
#: left. Shrink it; never add to it.
ALLOWED: dict[str, str] = {}

_CONFIG_NAMES = {"config", "conf"}   # not "params": network weights and MLflow's predict() use it
_RAW_TYPES = ("DictConfig", "ListConfig", "omegaconf", "OmegaConf", "RootConfig")


def _module(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@functools.lru_cache(maxsize=1)
def _trees() -> dict[str, ast.Module]:
    return {_module(p): ast.parse(p.read_text(), filename=str(p)) for p in sorted(PACKAGE.rglob("*.py"))}


def _main_source(tree: ast.Module) -> str | None:
    """The module a ``__main__.py`` imports its ``main`` from (``from pipeline.x.stage import main``)."""
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module and any(a.name == "main" for a in node.names):
            return node.module
    return None


def _is_entry_point(tree: ast.Module) -> bool:
    """A top-level ``main`` that calls ``stage_main(...)``, or a ``@hydra.main`` function."""
    for node in tree.body:
        if not isinstance(node, ast.FunctionDef):
            continue
        if any("hydra.main" in ast.unparse(d) for d in node.decorator_list):
            return True
        if node.name == "main" and any(isinstance(c, ast.Call) and ast.unparse(c.func).endswith("stage_main")
                                       for c in ast.walk(node)):
            return True
    return False


def dvc_stage_modules() -> set[str]:
    """The modules the ``dvc.yaml`` stages run (a package's ``__main__`` and the module of its ``main``)."""
    trees = _trees()
    modules = set()
    for stage in stage_definitions(load_dvc_yaml(REPO / "dvc.yaml")).values():
        name = entry_module(stage["cmd"])
        file = module_file(name, REPO)
        assert file is not None, f"dvc.yaml runs {name}, which has no source file"
        if file.name == "__init__.py":
            name = f"{name}.__main__"
            assert name in trees, f"dvc.yaml runs the package {name[:-9]}, which has no __main__.py"
            delegate = _main_source(trees[name])
            if delegate:
                modules.add(delegate)
        modules.add(name)
    return modules


def boundary_modules() -> set[str]:
    """Stage modules, other entry points, and the config boundary (module docstring)."""
    trees = _trees()
    entry = {name for name, tree in trees.items() if _is_entry_point(tree)}
    config = {name for name in trees if any(name == b or name.startswith(b + ".") for b in CONFIG_BOUNDARY)}
    return dvc_stage_modules() | entry | config


def _raw_config_parameter(arg: ast.arg) -> bool:
    annotation = ast.unparse(arg.annotation) if arg.annotation is not None else None
    if annotation is not None and any(t in annotation for t in _RAW_TYPES):
        return True
    configish = arg.arg.startswith("cfg_") or arg.arg.endswith("_cfg") or arg.arg in _CONFIG_NAMES
    if arg.arg == "cfg":
        return True   # the raw config's name, whatever its annotation: a typed group has its own name
    return configish and (annotation is None or annotation == "Any")


def _functions(tree: ast.Module):
    """``(qualified name, node)`` of every function and lambda in ``tree``."""
    def walk(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    yield name, child
                yield from walk(child, name + ".")
            elif isinstance(child, ast.Lambda):
                yield f"{prefix}<lambda:{child.lineno}>", child
                yield from walk(child, prefix)
            else:
                yield from walk(child, prefix)

    yield from walk(tree, "")


def raw_config_functions(trees: dict[str, ast.Module] | None = None,
                         boundary: set[str] | None = None) -> dict[str, list[str]]:
    """``module:function`` -> its raw-config parameters, for every function outside the boundary."""
    trees = _trees() if trees is None else trees
    boundary = boundary_modules() if boundary is None else boundary
    found = {}
    for module, tree in trees.items():
        if module in boundary:
            continue
        for name, node in _functions(tree):
            a = node.args
            args = [*a.posonlyargs, *a.args, *a.kwonlyargs, *(x for x in (a.vararg, a.kwarg) if x)]
            hits = [x.arg for x in args if _raw_config_parameter(x)]
            if hits:
                found[f"{module}:{name}"] = hits
    return found


def test_every_dvc_stage_runs_a_boundary_module():
    modules = dvc_stage_modules()
    assert "pipeline.comparison.stage" in modules and "pipeline.control.train" in modules
    assert modules <= boundary_modules()


def test_no_function_below_the_stage_modules_takes_the_raw_config():
    found = raw_config_functions()
    new = {k: v for k, v in found.items() if k not in ALLOWED}
    assert not new, ("these functions take the raw config; give them the typed values they use (the "
                     "dataclasses of pipeline.settings) as explicit arguments, converted once in the stage "
                     "module:\n" + "\n".join(f"  {k}({', '.join(v)})" for k, v in sorted(new.items())))


def test_the_allow_list_only_shrinks():
    found = raw_config_functions()
    stale = sorted(set(ALLOWED) - set(found))
    assert not stale, f"converted (or gone): delete them from ALLOWED: {stale}"


def test_the_check_cannot_be_fooled():
    """Every spelling of a raw config parameter is seen; typed groups and plain values pass."""
    source = '''
def a(cfg): ...
def b(x, *, cfg: "TrainConfig"): ...
def c(node: DictConfig): ...
def d(node: "omegaconf.DictConfig"): ...
def e(*args, **cfg): ...
def f(train_cfg, cfg_gust): ...
def g(config): ...
def g2(params, conf): ...
def h(settings: RootConfig): ...
def i(node: Any, config: Any = None): ...
class K:
    def m(self, conf): ...
    def n(self):
        def inner(cfg): ...
        return lambda cfg: cfg
def ok(train: TrainConfig, gust_cfg: GustConfig, config: dict, params, n: int = 3): ...
'''
    found = raw_config_functions({"pipeline.x": ast.parse(source)}, boundary=set())
    assert set(found) == {"pipeline.x:a", "pipeline.x:b", "pipeline.x:c", "pipeline.x:d", "pipeline.x:e",
                          "pipeline.x:f", "pipeline.x:g", "pipeline.x:g2", "pipeline.x:h", "pipeline.x:i", "pipeline.x:K.m",
                          "pipeline.x:K.n.inner", "pipeline.x:K.n.<lambda:16>"}
    assert raw_config_functions({"pipeline.x": ast.parse(source)}, boundary={"pipeline.x"}) == {}
