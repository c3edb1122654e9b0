"""docs/architecture.md: its layer table is what the import graph gives, and every concept it names exists."""

from __future__ import annotations

import importlib
import re

from pipeline.tools import architecture


def test_the_layer_table_is_current():
    text = architecture.DOC.read_text()
    assert architecture.render(text, architecture.generated_part()) == text, \
        "docs/architecture.md is stale: run `python -m pipeline.tools.architecture --write`"


def test_every_sub_package_imports_only_lower_layers_in_the_table():
    graph = architecture.package_graph()
    counts = architecture.lines_of_code()
    depth = architecture.layers(graph, [n for n in counts if n != "pipeline"])
    assert set(graph) <= set(depth)                          # every importing module is in the table
    for source, targets in graph.items():
        for target in targets:
            assert depth[target] < depth[source], (source, target)


def test_every_concept_named_in_the_doc_exists():
    names = re.findall(r"`(pipeline(?:\.\w+)+):(\w+)`", architecture.DOC.read_text())
    assert len(names) >= 15
    for module, symbol in names:
        assert hasattr(importlib.import_module(module), symbol), f"{module}:{symbol}"
