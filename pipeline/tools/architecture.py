"""``docs/architecture.md``'s generated part: the sub-packages in layers, from the import graph itself.

``python -m pipeline.tools.architecture --write`` rewrites the part of ``docs/architecture.md`` between the
``<!-- generated -->`` markers; ``--check`` (and ``tests/test_architecture.py``) fails when the committed file
differs from what the code gives, so the layer table cannot go stale (it changes only when an import between
sub-packages or a sub-package does). A sub-package's layer is the length of the longest import chain below it (0: it imports no other sub-package or top-level module; the top-level modules
such as ``config`` are layered like sub-packages); the table lists, per sub-package, what it is for
(:data:`PURPOSE`, one line per sub-package: a new sub-package without a line fails the check) and which
sub-packages it imports. ``--sizes`` prints the lines of code and share of each.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipeline.tools.stage_deps import PACKAGE, REPO_ROOT, import_cycles, package_graph

DOC = REPO_ROOT / "docs" / "architecture.md"
BEGIN, END = "<!-- generated: python -m pipeline.tools.architecture --write -->", "<!-- end of generated part -->"

PURPOSE = {
    "io": "file formats and their validation, core data types (ASEModel), errors, metric keys, the stage runner",
    "settings": "the typed config schema: one dataclass per config group, validated once",
    "sim": "the closed-loop core: modal plant, actuator and sensor chains, the implementation plant and its "
           "linear loop, controllers, engine (NumPy and numba), responses, margins",
    "model": "structure, DLM aerodynamics, RFA, gust, assembly of the ASE models, flutter checks",
    "actuators": "the ground-test rig and the identification of the actuator parameters",
    "control": "training (task, environment, SB3 and fast SAC, seeds, gates), export, deployment, registry",
    "baselines": "the model-based designs (damper, static gains, LQG) and their evaluation (stage baselines)",
    "verification": "the verification scenarios and the verify stage",
    "windtunnel": "the virtual wind tunnel and the comparison with the campaign",
    "comparison": "every controller side by side (stage controllers), the reduction-margin front",
    "report": "the HTML report, findings against the paper, tables for docs and dvc plots",
    "tools": "developer tools (not stages): code deps of the stages, import graph, this file, what reruns",
    # top-level modules of the package, layered like the sub-packages
    "config": "composing conf/ into params.yaml and loading it in the stages (module)",
    "numerics": "machine-independent floating point: one BLAS thread, one SIMD path (module)",
    "plotting": "one plotting style, PNG and SVG output (module)",
    "progress": "progress lines and bars, the stages' log format (module)",
    "sweep": "Hydra multirun sweeps over the training (module)",
}


def lines_of_code(root: Path = REPO_ROOT) -> dict[str, int]:
    """Non-blank lines per sub-package and per top-level module (``config`` for ``pipeline/config.py``; the
    package's ``__init__`` under ``pipeline``), the nodes of :func:`package_graph`."""
    counts: dict[str, int] = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        parts = path.relative_to(root / PACKAGE).parts
        name = parts[0] if len(parts) > 1 else (PACKAGE if path.stem == "__init__" else path.stem)
        counts[name] = counts.get(name, 0) + sum(1 for line in path.read_text().splitlines() if line.strip())
    return counts


def layers(graph: dict[str, dict[str, list[str]]], names) -> dict[str, int]:
    """Longest import chain below each sub-package (the graph has no cycle: tests/test_stage_contracts.py)."""
    depth: dict[str, int] = {}

    def visit(name: str) -> int:
        if name not in depth:
            depth[name] = 0
            depth[name] = 1 + max((visit(t) for t in graph.get(name, {})), default=-1)
        return depth[name]

    for name in names:
        visit(name)
    return depth


def generated_part(root: Path = REPO_ROOT) -> str:
    """The markdown between the markers."""
    if import_cycles(root):
        raise SystemExit("the sub-packages import each other in a circle: no layers (stage_deps --cycles)")
    counts = lines_of_code(root)
    graph = package_graph(root)
    subpackages = sorted(n for n in counts if n != PACKAGE)
    missing = [n for n in subpackages if n not in PURPOSE]
    if missing:
        raise SystemExit(f"pipeline/tools/architecture.py: PURPOSE has no line for {missing}")
    depth = layers(graph, subpackages)
    rows = ["| layer | sub-package | what it is for | imports |", "|---|---|---|---|"]
    for name in sorted(subpackages, key=lambda n: (depth[n], n)):
        imports = ", ".join(f"`{t}`" for t in sorted(graph.get(name, {})) if t in counts) or "--"
        rows.append(f"| {depth[name]} | `{name}` | {PURPOSE[name]} | {imports} |")
    summary = ("Sizes change with every edit, so they are not in this file: `python -m pipeline.tools.architecture "
               "--sizes` prints the lines and share of each.")
    return "\n".join([BEGIN, "", *rows, "", summary, "", END])


def sizes(root: Path = REPO_ROOT) -> list[str]:
    """One line per sub-package and top-level module: non-blank lines and share of the package, largest first."""
    counts = lines_of_code(root)
    total = sum(counts.values())
    return [f"{name:14s} {n:6d} lines {100 * n / total:5.1f} %"
            for name, n in sorted(counts.items(), key=lambda item: -item[1])] + [f"{'total':14s} {total:6d} lines"]


def render(text: str, part: str) -> str:
    """``text`` with its generated part replaced by ``part`` (appended when the markers are absent)."""
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        return head + part + rest.split(END, 1)[1]
    return text.rstrip("\n") + "\n\n" + part + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--write", action="store_true", help="rewrite docs/architecture.md's generated part")
    parser.add_argument("--check", action="store_true", help="exit 1 when docs/architecture.md is stale")
    parser.add_argument("--sizes", action="store_true", help="print the lines and share of each sub-package")
    args = parser.parse_args(argv)
    if args.sizes:
        print("\n".join(sizes()))
        return 0
    text = DOC.read_text() if DOC.exists() else ""
    wanted = render(text, generated_part())
    if args.write:
        DOC.write_text(wanted)
        print(f"{DOC}: {'rewritten' if wanted != text else 'already up to date'}")
        return 0
    if wanted != text:
        print(f"{DOC} is stale: run `python -m pipeline.tools.architecture --write`", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
