"""Code dependencies DVC can trust: each stage's import closure, and the import graph between and inside
sub-packages.

A stage's result depends on every ``pipeline`` module its entry point imports, directly or through others, at
module level or inside functions; an edit to any of them must rerun the stage. This module computes that
closure statically (AST, no import is executed):

- ``import pipeline.a.b`` and ``from pipeline.a import b`` (relative imports resolved), wherever they are;
- a string constant that names a ``pipeline`` module (e.g. the controller-kind registry's
  ``"pipeline.baselines"``, imported with :func:`importlib.import_module`), or a ``.py`` file beside the
  file that holds it (e.g. ``"pyfunc_policy.py"``, which MLflow loads by path);
- the ``__init__.py`` of every package on the way (Python runs them on import).

Usage::

    python -m pipeline.tools.stage_deps            # check: list the files each stage's deps miss (exit 1 if any)
    python -m pipeline.tools.stage_deps --write    # rewrite the pipeline/ entries of every stage's deps in dvc.yaml
    python -m pipeline.tools.stage_deps --cycles   # list the import cycles between sub-packages and between the
                                                   # modules of one sub-package (exit 1 if any)

``--write`` keeps each stage's other deps (data files, in their order) and replaces its ``pipeline/...``
entries by the sorted closure, so the deps are exact: no stale folder dependency reruns a stage for an
unrelated edit. ``tests/test_stage_contracts.py`` fails when a closure file is not covered by a stage's deps.
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from functools import lru_cache
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "pipeline"
_MODULE_NAME = re.compile(r"^pipeline(\.[A-Za-z_][A-Za-z0-9_]*)+$")
_SIBLING_FILE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\.py$")


# ---- modules and their files ---------------------------------------------------------------------------------
def module_file(name: str, root: Path = REPO_ROOT) -> Path | None:
    """The source file of module ``name`` (``pkg/__init__.py`` for a package), or None if there is none."""
    base = root.joinpath(*name.split("."))
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def module_name(path: Path, root: Path = REPO_ROOT) -> str:
    parts = list(Path(path).resolve().relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _parents(name: str) -> list[str]:
    """``pipeline.a.b`` -> ``["pipeline", "pipeline.a"]`` (the packages Python initialises first)."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


@lru_cache(maxsize=None)
def imported_modules(path: Path, root: Path = REPO_ROOT) -> frozenset[str]:
    """The ``pipeline`` modules that the file ``path`` imports (anywhere in it), as existing module names."""
    path = Path(path)
    tree = ast.parse(path.read_text(), filename=str(path))
    here = module_name(path, root)
    package = here if _is_package(path) else here.rpartition(".")[0]
    found: set[str] = set()

    def add(name: str) -> bool:
        if (name == PACKAGE or name.startswith(PACKAGE + ".")) and module_file(name, root) is not None:
            found.add(name)
            return True
        return False

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                name = alias.name
                while name and not add(name):        # "import pipeline.a.b" binds pipeline.a.b (or its package)
                    name = name.rpartition(".")[0]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for alias in node.names:
                if not add(f"{base}.{alias.name}"):   # a submodule, else a name defined in the module itself
                    add(base)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _MODULE_NAME.match(node.value):
            add(node.value)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _SIBLING_FILE.match(node.value) \
                and (path.parent / node.value).is_file():
            add(module_name(path.parent / node.value, root))   # a module loaded by file name (MLflow pyfunc)
    found.discard(here)
    return frozenset(found)


def import_closure(entry: str, root: Path = REPO_ROOT) -> set[Path]:
    """Every file of the ``pipeline`` package that running module ``entry`` (``python -m entry``) imports,
    relative to ``root``; a package entry runs its ``__main__.py``."""
    start = module_file(entry, root)
    if start is None:
        raise FileNotFoundError(f"module {entry}: no file under {root}")
    if _is_package(start) and (start.parent / "__main__.py").is_file():
        start_files = [start, start.parent / "__main__.py"]
    else:
        start_files = [start]
    seen: set[Path] = set()
    todo = list(start_files) + [module_file(p, root) for p in _parents(entry)]
    while todo:
        path = todo.pop()
        if path is None or path in seen:
            continue
        seen.add(path)
        for name in imported_modules(path, root):
            todo.append(module_file(name, root))
            todo.extend(module_file(p, root) for p in _parents(name))
    return {p.relative_to(root) for p in seen}


# ---- dvc.yaml --------------------------------------------------------------------------------------------------
def _yaml():
    from ruamel.yaml import YAML

    yaml = YAML()
    yaml.preserve_quotes = True
    yaml.width = 4096
    yaml.indent(mapping=2, sequence=4, offset=2)
    return yaml


def load_dvc_yaml(path: Path = REPO_ROOT / "dvc.yaml"):
    return _yaml().load(Path(path).read_text())


def stage_definitions(doc) -> dict:
    """Stage name -> its definition (the ``do`` block for ``foreach`` stages, which share one command)."""
    return {name: (stage["do"] if "foreach" in stage else stage) for name, stage in doc["stages"].items()}


def entry_module(cmd: str) -> str:
    """The module of a ``python -m <module> ...`` command."""
    match = re.search(r"python3?\s+-m\s+([A-Za-z0-9_.]+)", str(cmd))
    if not match:
        raise ValueError(f"not a `python -m <module>` command: {cmd!r}")
    return match.group(1)


def _dep_path(entry) -> str:
    return str(next(iter(entry))) if isinstance(entry, dict) else str(entry)


def is_code_dep(path: str) -> bool:
    return path == PACKAGE or path.startswith(PACKAGE + "/")


def covered(file: Path, deps: list[str]) -> bool:
    """Whether ``file`` (relative) is one of ``deps`` or lies inside a folder of them."""
    return any(file == Path(d) or Path(d) in file.parents for d in deps)


def missing_deps(doc, root: Path = REPO_ROOT) -> dict[str, list[str]]:
    """Stage name -> closure files its deps do not cover (only stages with something missing)."""
    out = {}
    for name, stage in stage_definitions(doc).items():
        deps = [_dep_path(d) for d in stage.get("deps") or []]
        closure = import_closure(entry_module(stage["cmd"]), root)
        missing = sorted(str(f) for f in closure if not covered(f, deps))
        if missing:
            out[name] = missing
    return out


def write_deps(path: Path = REPO_ROOT / "dvc.yaml", root: Path = REPO_ROOT) -> bool:
    """Replace the ``pipeline/`` entries of every stage's deps by its sorted closure; returns whether
    ``dvc.yaml`` changed."""
    from io import StringIO

    path = Path(path)
    text = path.read_text()
    doc = _yaml().load(text)
    for stage in stage_definitions(doc).values():
        deps = stage["deps"]
        closure = sorted(str(f) for f in import_closure(entry_module(stage["cmd"]), root))
        if [_dep_path(d) for d in deps if is_code_dep(_dep_path(d))] == closure:
            continue
        # edited item by item, so that the comments on the other deps stay with them
        for i in reversed(range(len(deps))):
            if is_code_dep(_dep_path(deps[i])):
                del deps[i]
        deps.extend(closure)
    buffer = StringIO()
    _yaml().dump(doc, buffer)
    if buffer.getvalue() == text:
        return False
    path.write_text(buffer.getvalue())
    return True


# ---- the import graph between sub-packages ---------------------------------------------------------------------
def layer_of(name: str) -> str:
    """The sub-package (or top-level module) a module belongs to: ``pipeline.control.env`` -> ``control``."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def package_graph(root: Path = REPO_ROOT) -> dict[str, dict[str, list[str]]]:
    """``{layer: {imported layer: ["file -> module", ...]}}`` over every file of the package."""
    graph: dict[str, dict[str, list[str]]] = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        here = module_name(path, root)
        source = layer_of(here)
        if source == PACKAGE:
            continue
        for name in sorted(imported_modules(path, root)):
            target = layer_of(name)
            if target not in (source, PACKAGE):
                graph.setdefault(source, {}).setdefault(target, []).append(
                    f"{path.relative_to(root)} -> {name}")
    return graph


def _strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Groups of nodes that reach each other (Tarjan's strongly connected components of more than one node),
    each sorted, the list sorted; ``graph`` maps a node to the nodes it points to."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(set(graph) | {t for targets in graph.values() for t in targets}):
        if node not in index:
            visit(node)
    return sorted(groups)


def import_cycles(root: Path = REPO_ROOT) -> list[list[str]]:
    """Groups of sub-packages that import each other (strongly connected components of more than one of
    :func:`package_graph`), each sorted; empty when the layering has no cycle."""
    return _strongly_connected({k: set(v) for k, v in package_graph(root).items()})


# ---- the import graph inside each sub-package ------------------------------------------------------------------
def module_graph(root: Path = REPO_ROOT) -> dict[str, set[str]]:
    """``{module: {module of the same sub-package it imports}}`` over every file of the package.

    The imports are those of :func:`imported_modules` -- module level, inside functions, and module names in
    strings (an importlib registry) -- so a circle closed by a function-level import is a circle. A package's
    ``__init__`` is a module of its sub-package (``pipeline.sim`` for ``pipeline/sim/__init__.py``)."""
    graph: dict[str, set[str]] = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        here = module_name(path, root)
        if layer_of(here) == PACKAGE:
            continue
        for name in imported_modules(path, root):
            if layer_of(name) == layer_of(here):
                graph.setdefault(here, set()).add(name)
    return graph


def module_cycles(root: Path = REPO_ROOT) -> list[list[str]]:
    """Groups of modules of one sub-package that import each other, directly or around a circle (strongly
    connected components of :func:`module_graph`), each sorted; empty when every sub-package is layered."""
    return _strongly_connected(module_graph(root))


def module_cycle_edges(group: list[str], root: Path = REPO_ROOT) -> list[str]:
    """The imports that tie the modules of ``group`` together: ``"a -> b"`` lines."""
    graph = module_graph(root)
    members = set(group)
    return [f"{a} -> {b}" for a in sorted(members) for b in sorted(graph.get(a, ())) if b in members]


def cycle_edges(group: list[str], root: Path = REPO_ROOT) -> list[str]:
    """The imports that tie ``group`` together: ``"a -> b: file -> module"`` lines."""
    graph = package_graph(root)
    members = set(group)
    return [f"{a} -> {b}: {why}" for a in sorted(members) for b, whys in sorted(graph.get(a, {}).items())
            if b in members for why in whys]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--write", action="store_true", help="rewrite the code deps in dvc.yaml")
    parser.add_argument("--cycles", action="store_true",
                        help="list the import cycles between sub-packages and inside each")
    parser.add_argument("--dvc-yaml", type=Path, default=REPO_ROOT / "dvc.yaml")
    args = parser.parse_args(argv)
    if args.cycles:
        groups, modules = import_cycles(), module_cycles()
        for group in groups:
            print(f"cycle between {', '.join(group)}:")
            for line in cycle_edges(group):
                print(f"  {line}")
        for group in modules:
            print(f"cycle between modules {', '.join(group)}:")
            for line in module_cycle_edges(group):
                print(f"  {line}")
        return 1 if groups or modules else 0
    if args.write:
        changed = write_deps(args.dvc_yaml)
        print(f"{args.dvc_yaml}: {'code deps rewritten' if changed else 'already up to date'}")
        return 0
    missing = missing_deps(load_dvc_yaml(args.dvc_yaml))
    for stage, files in missing.items():
        print(f"{stage}: deps miss {', '.join(files)}")
    if missing:
        print("run `python -m pipeline.tools.stage_deps --write` to regenerate them", file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
