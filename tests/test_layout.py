"""The layout rules (docs/architecture.md), read from the source with ``ast``:

- no import cycles among sonify's modules, counting every import statement wherever it is
  (function-level imports included: they only hide a cycle until the function runs);
- no module outside tests/ over 500 lines;
- the dependency rule: the leaves (sonify.testing.static.LEAVES, the ones docs/architecture.md
  names) import no other sonify module but each other; sonify.stereo and sonify.encoders import
  only the leaves (and their own package's modules); only the wiring packages the doc names import
  those two, and the registry's other users it names import the registry alone;
- the encoder author's API imports from one place, and every encoder module imports first.

The folders stereo/, encoders/ and presets/ install as sonify.stereo, sonify.encoders and
sonify.presets, so their files are named that way here. An edge goes to the module an import names
(``from a.b import c`` names a.b.c when c is a module, else a.b); a package's ``__init__`` running
before its submodules is Python's order, not a dependency, so it adds no edge.
"""

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import sonify.testing.static as leaves

ROOT = Path(__file__).resolve().parents[1]
#: folder -> the dotted package it installs as
PACKAGES = {"sonify": "sonify", "stereo": "sonify.stereo", "encoders": "sonify.encoders", "presets": "sonify.presets"}
LEAVES = set(leaves.LEAVES)  # one list of the leaves, shared with check_encoder's 'imports' rule
MAX_LINES = 500


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the installed sonify tree."""
    out = {}
    for folder, dotted in PACKAGES.items():
        base = ROOT / folder
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            if not (path.parent / "__init__.py").exists():
                continue  # a script in a data folder, not a module
            out[".".join([dotted, *parts])] = path
    return out


MODULES = modules()


def imports_of(name: str, path: Path) -> set[str]:
    """The sonify modules ``name`` imports, anywhere in the file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in MODULES:  # import a.b.c.name -> the module that holds it
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
            elif t == name:
                found.add(t)  # a module importing itself is a cycle too
    return found


GRAPH = {name: imports_of(name, path) for name, path in MODULES.items()}


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (as a closed path a -> ... -> a) per strongly connected component that has one."""
    index, low, stack, on, comps = {}, {}, [], set(), []
    counter = [0]

    def visit(v):  # Tarjan, iterative enough for this graph's depth
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            comps.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    cycles = []
    for comp in comps:
        members = set(comp)
        start = min(comp)
        if len(comp) == 1 and start not in graph.get(start, ()):
            continue
        # shortest path from start back to start inside the component (breadth first)
        prev, frontier, path = {}, [start], None
        while frontier and path is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & members):
                    if w == start:
                        path = [v]
                        break
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if path:
                    break
            frontier = nxt
        while path[-1] != start:
            path.append(prev[path[-1]])
        cycles.append([start] + path[::-1][1:] + [start] if len(path) > 1 else [start, start])
    return cycles


def test_the_walk_sees_the_whole_tree():
    for name in ("sonify.grid", "sonify.pipeline", "sonify.stereo", "sonify.stereo.frontend", "sonify.encoders",
                 "sonify.encoders.tonal", "sonify.encoders.registry", "sonify.presets", "sonify.testing"):
        assert name in MODULES, name
    assert "sonify.encoders.base" in GRAPH["sonify.encoders.registry"]
    assert "sonify.grid" in GRAPH["sonify.encoders.base"]


def test_the_cycle_finder_finds_a_cycle_through_a_function_level_import(tmp_path):
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"d"}, "e": {"a"}}
    cycles = find_cycles(graph)
    assert sorted(map(tuple, cycles)) == [("a", "b", "c", "a"), ("d", "d")]
    probe = tmp_path / "probe.py"
    probe.write_text("import os\n\ndef f():\n    from sonify.grid import DepthGrid\n\n"
                     "class C:\n    def g(self):\n        from ..audio import engine\n")
    assert imports_of("sonify.render.probe", probe) == {"sonify.grid", "sonify.audio.engine"}


def test_no_import_cycles():
    cycles = find_cycles(GRAPH)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_module_outside_tests_is_over_500_lines():
    skip = {"tests", ".git", "build", "dist", ".venv", "venv", "node_modules"}
    long = []
    for dirpath, dirnames, filenames in os.walk(ROOT):
        dirnames[:] = [d for d in dirnames if d not in skip and not d.endswith(".egg-info") and not d.startswith(".")]
        for f in filenames:
            if f.endswith(".py"):
                p = Path(dirpath) / f
                n = len(p.read_text().splitlines())
                if n > MAX_LINES:
                    long.append(f"{p.relative_to(ROOT)} ({n} lines)")
    assert not long, f"modules over {MAX_LINES} lines: " + ", ".join(sorted(long))


def _outside(name: str, allowed) -> list[str]:
    return sorted(t for t in GRAPH[name] if not allowed(t))


@pytest.mark.parametrize("leaf", sorted(LEAVES))
def test_leaves_import_only_leaves(leaf):
    assert leaf in MODULES
    bad = _outside(leaf, lambda t: t in LEAVES)
    assert not bad, f"{leaf} is a leaf but imports {', '.join(bad)}"


@pytest.mark.parametrize("package", ["sonify.stereo", "sonify.encoders"])
def test_plugin_packages_import_only_the_leaves(package):
    members = [m for m in MODULES if m == package or m.startswith(package + ".")]
    assert len(members) > 3
    bad = {m: _outside(m, lambda t: t in LEAVES or t == package or t.startswith(package + ".")) for m in members}
    bad = {m: v for m, v in bad.items() if v}
    assert not bad, "; ".join(f"{m} imports {', '.join(v)}" for m, v in sorted(bad.items()))


def test_encoder_modules_never_import_their_package():
    """Inside sonify.encoders, modules use full paths (sonify.encoders.base), never the package
    ``__init__``, which imports the registry and so would form a cycle."""
    for m in MODULES:
        if m.startswith("sonify.encoders."):
            assert "sonify.encoders" not in GRAPH[m], f"{m} imports the sonify.encoders package"


def _fresh(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_every_encoder_module_imports_first_in_a_fresh_interpreter():
    names = [m for m in MODULES if m.startswith("sonify.encoders")] + ["sonify.testing"]
    for m in names:
        r = _fresh(f"import {m}")
        assert r.returncode == 0, f"import {m}: {r.stderr[-2000:]}"


def test_the_encoder_api_imports_from_one_place_and_the_entry_points_load():
    import tomllib

    builtins = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]["sonify.encoders"]
    assert len(builtins) == 8, builtins
    r = _fresh("from sonify.encoders import (Cues, DepthGrid, Encoder, Event, HapticFrame, ParameterError, Voice,"
               " VoiceArrays, VoiceLayout, available, get, param)\n"
               "import sonify.params, sonify.errors, sonify.grid, sonify.cues, sonify.encoders.base as b\n"
               "assert param is sonify.params.param and ParameterError is sonify.errors.ParameterError\n"
               "assert Encoder is b.Encoder and DepthGrid is sonify.grid.DepthGrid and Cues is sonify.cues.Cues\n"
               "found = available()\n"
               f"builtins = {dict(builtins)!r}\n"
               "assert set(builtins) <= set(found), (builtins, found)\n"
               "assert all(f'{found[n].__module__}:{found[n].__name__}' == v for n, v in builtins.items())\n"
               "assert all(issubclass(c, Encoder) for c in found.values())\n"
               "assert get('tonal').__module__ == 'sonify.encoders.tonal'\n")
    assert r.returncode == 0, r.stderr[-2000:]


# --- the dependency rule as docs/architecture.md states it, held to the import graph ---------------

ARCH = (ROOT / "docs" / "architecture.md").read_text()
PLUGIN_PACKAGES = ("sonify.stereo", "sonify.encoders")
REGISTRY = "sonify.encoders.registry"


def _rule_text(text: str) -> str:
    return text[text.index("## The dependency rule"):text.index("## User-facing conventions")]


def doc_rule(text: str = ARCH) -> tuple[set[str], set[str], set[str]]:
    """(the leaves, the wiring packages, the registry's other users) as the section names them:
    "The leaves — `a`, `b` — import …", "Only the wiring (`a`, …) imports …", "Two modules
    besides it import the registry, …: `a` and `b`, to record …"."""
    rule = " ".join(_rule_text(text).split())
    names = lambda part: set(re.findall(r"`(sonify[\w.]*)`", part))  # noqa: E731
    leaves = names(re.search(r"The leaves — (.*?) — import", rule).group(1))
    wiring = names(re.search(r"Only the wiring \((.*?)\) imports", rule).group(1))
    users = names(re.search(r"besides it import the registry.*?nothing else of either: (.*?), to record", rule).group(1))
    return leaves, wiring, users


def rule_breaks(graph: dict[str, set[str]], wiring: set[str], users: set[str]) -> list[str]:
    """Imports of sonify.stereo / sonify.encoders from outside them that the rule does not allow:
    only the wiring packages import them, and the registry's named users import the registry only."""
    inside = lambda m, pkgs: any(m == p or m.startswith(p + ".") for p in pkgs)  # noqa: E731
    bad = []
    for m, deps in sorted(graph.items()):
        if inside(m, PLUGIN_PACKAGES) or inside(m, wiring):
            continue
        for d in sorted(deps):
            if inside(d, PLUGIN_PACKAGES) and not (m in users and d == REGISTRY):
                bad.append(f"{m} imports {d}")
    return bad


def test_the_leaves_are_the_ones_the_doc_names():
    leaves, _, _ = doc_rule()
    assert leaves == {x for x in LEAVES if not any(x.startswith(o + ".") for o in LEAVES)}
    assert all(x in leaves or any(x.startswith(o + ".") for o in leaves) for x in LEAVES)


def test_only_the_wiring_and_the_named_registry_users_import_stereo_and_encoders():
    """Every module outside sonify.stereo and sonify.encoders that imports either is in a wiring
    package the doc names, or is one of the registry's users it names and imports nothing else of
    them; and every name in the doc still does so (no stale entry)."""
    _, wiring, users = doc_rule()
    assert {"sonify.pipeline", "sonify.cli"} <= wiring and users, (wiring, users)
    breaks = rule_breaks(GRAPH, wiring, users)
    assert not breaks, "docs/architecture.md's dependency rule is broken: " + "; ".join(breaks)
    for u in users:
        assert REGISTRY in GRAPH[u], f"{u} is named as a registry user but does not import it"
    for w in wiring:
        members = [m for m in GRAPH if m == w or m.startswith(w + ".")]
        assert any(d.startswith(PLUGIN_PACKAGES) for m in members for d in GRAPH[m]), \
            f"{w} is named as wiring but imports neither sonify.stereo nor sonify.encoders"


def test_the_rule_check_sees_an_unnamed_importer():
    """Without the doc's registry users, render.sidecar and experiments.prepare break the rule; a
    registry user that imports more of sonify.encoders than the registry breaks it too."""
    _, wiring, users = doc_rule()
    bad = rule_breaks(GRAPH, wiring, set())
    assert "sonify.render.sidecar imports sonify.encoders.registry" in bad
    assert "sonify.experiments.prepare imports sonify.encoders.registry" in bad
    graph = dict(GRAPH, **{"sonify.render.sidecar": GRAPH["sonify.render.sidecar"] | {"sonify.encoders.tonal"}})
    assert rule_breaks(graph, wiring, users) == ["sonify.render.sidecar imports sonify.encoders.tonal"]
