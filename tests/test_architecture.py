"""Imports flow one way: no cycle between modules, no import against the layering (the rules
and the graph are in ``tools/import_graph.py``; docs/architecture.md draws them)."""

from __future__ import annotations

import importlib.util
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

KNOWN_VIOLATIONS: set[str] = set()
"""Breaks that exist and are being removed (none today). The test fails when one is gone too,
so that this set is emptied as they go."""


@pytest.fixture(scope="module")
def graph():
    spec = importlib.util.spec_from_file_location(
        "import_graph", ROOT / "tools" / "import_graph.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["import_graph"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_no_new_cycle_or_layer_violation(graph):
    found = graph.violations(graph.imports(), graph.modules())
    new = sorted(found - KNOWN_VIOLATIONS)
    assert not new, "imports against the architecture:\n" + "\n".join(new)


def test_known_violations_are_still_there(graph):
    found = graph.violations(graph.imports(), graph.modules())
    gone = sorted(KNOWN_VIOLATIONS - found)
    assert not gone, "fixed, remove from KNOWN_VIOLATIONS:\n" + "\n".join(gone)


def test_every_module_belongs_to_a_package(graph):
    assert [m for m in graph.modules() if graph.package_of(m) is None] == []


def test_the_rules_themselves_have_no_cycle(graph):
    """A package may import only packages that may not import it back."""
    rules = graph.MAY_IMPORT
    for a, allowed in rules.items():
        for b in allowed - {a}:
            assert a not in rules.get(b, set()), f"{a} and {b} may import each other"
    for pkg in ("ground", "maps", "osm", "spotting", "signs", "photos", "sim", "eval"):
        assert "cli" not in rules[pkg] and "serve" not in rules[pkg]
    assert rules["ground"] == {"ground"}
    assert {"signs", "maps", "osm"}.isdisjoint(rules["spotting"])
    assert "signs" not in rules["maps"] | rules["osm"]
    assert {"sim", "eval"}.isdisjoint(rules["signs"] | rules["photos"])


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    src = tmp_path / "src"
    for name, text in files.items():
        f = src / "geosense" / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(textwrap.dedent(text))
    return src


def test_the_checker_sees_lazy_imports_cycles_and_layer_breaks(graph, tmp_path):
    """The checker on a package made up here: it must find what is wrong in it."""
    src = _package(
        tmp_path,
        {
            "__init__.py": "",
            "geo.py": "def f():\n    from geosense.maps import M  # lazy, and upward\n",
            "maps.py": "from geosense import geo\nM = 1\n",
            "signs/__init__.py": "",
            "signs/a.py": "from . import b\n",
            "signs/b.py": "def g():\n    from geosense.signs.a import x\n",
            "cli/__init__.py": "",
            "demo.py": "from geosense.cli import main\n",
            "extra.py": "",
        },
    )
    edges = graph.imports(src)
    assert graph.Edge("geosense.geo", "geosense.maps", 2, True) in edges
    assert graph.Edge("geosense.signs.a", "geosense.signs.b", 1, False) in edges
    found = graph.violations(edges, graph.modules(src))
    assert found == {
        "cycle: geosense.geo <-> geosense.maps",
        "cycle: geosense.signs.a <-> geosense.signs.b",
        "layer: geosense.geo -> geosense.maps (ground may not import maps)",
        "layer: geosense.demo -> geosense.cli (demo may not import cli)",
        "unplaced: geosense.extra",
    }


def test_the_picture_is_drawn(graph, tmp_path):
    png = tmp_path / "g.png"
    graph.draw(graph.imports(), png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    with Image.open(png) as im:
        assert im.size[0] > 500 and im.size[1] > 500
