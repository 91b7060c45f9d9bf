#!/usr/bin/env python3
"""The import graph of ``src/geosense``, read from the source with ``ast``, and its rules.

Every ``import`` and ``from ... import`` counts, wherever it stands: at the top of a module,
inside a function (a lazy import), under ``if TYPE_CHECKING``. Modules are grouped into
packages (:data:`PACKAGES`); :data:`MAY_IMPORT` says which packages each one may import. The
architecture test (``tests/test_architecture.py``) fails on any import cycle between modules
and on any import against these rules.

    python tools/import_graph.py                  # the package graph and every violation
    python tools/import_graph.py --check          # exit 1 when there is a violation
    python tools/import_graph.py --png docs/architecture.png   # draw the package graph
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

GROUND = ("_version", "geo", "text", "atomic", "errors", "config", "imagefile")
"""Modules of the ground floor: ``geosense.<name>``."""

PACKAGES: dict[str, tuple[str, ...]] = {
    "api": ("geosense",),
    "ground": tuple(f"geosense.{m}" for m in GROUND),
    "parallel": ("geosense.parallel",),
    "maps": ("geosense.maps", "geosense.tiles"),
    "osm": ("geosense.osm",),
    "spotting": ("geosense.spotting",),
    "signs": ("geosense.signs",),
    "photos": ("geosense.photos",),
    "sim": ("geosense.sim",),
    "eval": ("geosense.eval",),
    "demo": ("geosense.demo",),
    "serve": ("geosense.serve",),
    "cli": ("geosense.cli", "geosense.__main__"),
}
"""Package -> the modules (and everything below them) it consists of. ``api`` is the lazy
facade ``geosense/__init__.py`` alone."""

_BELOW_SIGNS = {"ground", "parallel", "maps", "osm", "spotting"}
MAY_IMPORT: dict[str, set[str]] = {
    "ground": {"ground"},
    "parallel": {"ground"},
    "maps": {"ground", "maps"},
    "osm": {"ground", "maps", "osm"},
    "spotting": {"ground", "parallel", "spotting"},
    "signs": _BELOW_SIGNS | {"signs"},
    "photos": _BELOW_SIGNS | {"signs", "photos"},
    "sim": _BELOW_SIGNS | {"signs", "photos", "sim"},
    "eval": _BELOW_SIGNS | {"signs", "photos", "sim", "eval"},
    "demo": _BELOW_SIGNS | {"signs", "photos", "sim", "eval", "demo"},
    "serve": _BELOW_SIGNS | {"signs", "photos", "serve"},
    "cli": set(PACKAGES) - {"api"},
    "api": set(PACKAGES) - {"cli", "serve"},
}
"""Package -> the packages it may import. The ground floor imports nothing above it; reading
text (``spotting``) needs no map; maps and OSM never import the localizers; ``sim`` and
``eval`` stand above both pipelines; only the command line imports ``cli`` or ``serve``."""

POSITIONS: dict[str, tuple[float, float]] = {
    "ground": (5.0, 0.0),
    "maps": (2.6, 1.7), "spotting": (7.4, 1.7), "parallel": (9.4, 1.0),
    "osm": (0.8, 3.3), "signs": (5.0, 3.6),
    "photos": (7.6, 5.2),
    "sim": (3.0, 6.8), "serve": (9.2, 6.8),
    "eval": (5.6, 8.3),
    "demo": (2.6, 9.8),
    "cli": (6.2, 11.2), "api": (9.2, 11.2),
}  # fmt: skip
"""Where the picture puts each package: the ground floor at the bottom, the command line at
the top, so that an allowed import points downwards."""


@dataclass(frozen=True, order=True)
class Edge:
    """``source`` imports ``target`` (module names) at ``line``; ``lazy``: inside a function."""

    source: str
    target: str
    line: int
    lazy: bool


def module_name(path: Path, src: Path = SRC) -> str:
    """``src/geosense/signs/locate.py`` -> ``geosense.signs.locate`` (a package's
    ``__init__.py`` -> the package)."""
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(src: Path = SRC, top: str = "geosense") -> dict[str, Path]:
    """Module name -> file, for every ``.py`` file of the package ``top`` under ``src``."""
    return {module_name(p, src): p for p in sorted((src / top).rglob("*.py"))}


def _resolve(name: str, known: dict[str, Path]) -> str | None:
    """The known module ``name`` refers to (itself, or the nearest package above it)."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
    return ".".join([*base, *([node.module] if node.module else [])])


def imports(src: Path = SRC, top: str = "geosense") -> list[Edge]:
    """Every import between modules of ``top`` (``ast``; lazy imports included)."""
    known = modules(src, top)
    edges: set[Edge] = set()
    for name, path in known.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        for node, lazy in _walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _absolute(node, name, is_package)
                # ``from geosense.signs import locate``: the submodule when there is one
                targets = [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                if t != top and not t.startswith(top + "."):
                    continue
                resolved = _resolve(t, known)
                if resolved is not None and resolved != name:
                    edges.add(Edge(name, resolved, node.lineno, lazy))
    return sorted(edges)


def _walk(tree: ast.AST) -> list[tuple[ast.AST, bool]]:
    out: list[tuple[ast.AST, bool]] = []

    def visit(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = lazy or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            if isinstance(child, ast.Import | ast.ImportFrom):
                out.append((child, lazy))
            visit(child, inner)

    visit(tree, False)
    return out


def package_of(module: str) -> str | None:
    """The package (:data:`PACKAGES`) ``module`` belongs to, or ``None``."""
    best: tuple[int, str] | None = None
    for pkg, roots in PACKAGES.items():
        for r in roots:
            if module == r or ("." in r and module.startswith(r + ".")):
                if best is None or len(r) > best[0]:
                    best = (len(r), pkg)
    return best[1] if best else None


def cycles(edges: list[Edge]) -> list[list[str]]:
    """The import cycles: strongly connected groups of more than one module (Tarjan)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for e in edges:
        graph[e.source].add(e.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            strong(v)
    return sorted(out)


def violations(edges: list[Edge], mods: dict[str, Path] | None = None) -> set[str]:
    """Every break of the rules, one string each (stable, so a test can list known ones):

    * ``"cycle: a <-> b"`` (or ``a -> b -> c -> a``) for each import cycle;
    * ``"layer: a -> b (p may not import q)"`` for each import against :data:`MAY_IMPORT`;
    * ``"unplaced: m"`` for a module that belongs to no package.
    """
    out: set[str] = set()
    for group in cycles(edges):
        out.add("cycle: " + (" <-> ".join(group) if len(group) == 2 else " -> ".join(group)))
    for e in edges:
        src, dst = package_of(e.source), package_of(e.target)
        if src is None or dst is None:
            continue
        if dst not in MAY_IMPORT.get(src, set()):
            out.add(f"layer: {e.source} -> {e.target} ({src} may not import {dst})")
    for m in mods or {}:
        if package_of(m) is None:
            out.add(f"unplaced: {m}")
    return out


def package_edges(edges: list[Edge]) -> dict[tuple[str, str], int]:
    """``(package, package) -> number of module imports`` between different packages."""
    count: dict[tuple[str, str], int] = defaultdict(int)
    for e in edges:
        a, b = package_of(e.source), package_of(e.target)
        if a and b and a != b:
            count[(a, b)] += 1
    return dict(sorted(count.items()))


def draw(edges: list[Edge], path: Path) -> None:
    """The package graph as a PNG: packages placed by layer (:data:`POSITIONS`), an arrow per
    importing pair, its width growing with the number of imports; forbidden imports in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch

    present = {package_of(e.source) for e in edges} | {package_of(e.target) for e in edges}
    pos = {n: xy for n, xy in POSITIONS.items() if n in present}
    fig, ax = plt.subplots(figsize=(9, 10))
    for (a, b), n in package_edges(edges).items():
        if a not in pos or b not in pos:
            continue
        bad = b not in MAY_IMPORT.get(a, set())
        arrow = FancyArrowPatch(
            pos[a], pos[b], arrowstyle="-|>", mutation_scale=14, shrinkA=22, shrinkB=22,
            connectionstyle="arc3,rad=0.12", lw=0.6 + 0.35 * min(n, 12),
            color="#c0392b" if bad else "#7f8c8d", alpha=0.9 if bad else 0.55,
        )  # fmt: skip
        ax.add_patch(arrow)
    for n, (x, y) in pos.items():
        ax.text(x, y, n, ha="center", va="center", fontsize=12, zorder=3,
                bbox={"boxstyle": "round,pad=0.5", "fc": "#eaf2f8", "ec": "#2c3e50"})  # fmt: skip
    ax.set_xlim(-0.3, 10.3)
    ax.set_ylim(-0.8, 12.0)
    ax.axis("off")
    ax.set_title("geosense: which package imports which (arrow: imports; red: against the rules)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when a rule is broken")
    ap.add_argument("--png", type=Path, help="draw the package graph into this PNG file")
    args = ap.parse_args(argv)
    edges = imports()
    for (a, b), n in package_edges(edges).items():
        print(f"{a:>9} -> {b:<9} {n:3d} import(s)")
    found = violations(edges, modules())
    for v in sorted(found):
        print(v)
    if args.png:
        draw(edges, args.png)
        print(f"wrote {args.png}")
    return 1 if args.check and found else 0


if __name__ == "__main__":
    sys.exit(main())
