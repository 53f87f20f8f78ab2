"""The import structure of cfframe and its plugins, read from the source with ``ast``.

One house, clean layers: every ``.py`` file under ``cfframe/`` and ``plugins/`` is parsed
(nothing is imported), and every import statement is collected, at module level or inside
a function, class or ``if`` block alike.  Relative imports are resolved to module names;
``from X import name`` counts as importing ``X.name`` when that is a module, else ``X``.
``pkg/__init__.py`` is the module ``pkg``.  An import of ``a.b.c`` is an arrow to
``a.b.c`` only: Python also runs the parents' ``__init__`` files, but they are not counted,
so that ``from . import registry`` is an arrow to ``cfframe.registry`` and not to the
package face.

Rules:

(a) the core (``cfframe``) never imports a plugin package (``cfframe_*``);
(b) a plugin imports only itself, the core's public modules (no name component starting
    with ``_``) and third-party libraries -- never another plugin;
(c) no import cycle (strongly connected component) among the modules of the core and the
    plugins; an ``__init__`` importing its own submodules is fine, a submodule importing its
    package back is a cycle;
(d) layers: every core module has a layer in ``LAYERS`` (lower = more basic), and every
    import in the core goes to the same or a lower layer ("no arrow running back up").

The layers of the core (a key names a module, or a package with everything inside it;
the package face ``cfframe`` itself is matched exactly)::

    0  errors, units, version, hookspecs, options    words and rules everything speaks
    1  interfaces, records                            the seams' contracts + exchanged records
    2  physics, numerics, exact                       formulas and shared numerics
    3  fields, layout, io, registry, progress,        the machinery built on the contracts
       diagnostics, quadrupole, stepping, testing,
       initial_data, scenes
    4  scene, analyses, evolve, gw, bench             a run and what is measured on it
    5  compare, envelopes, sweep, cli                 drivers of many runs, command lines
    6  cfframe (the package face)                     on top of everything

A new core module without a layer fails ``test_every_core_module_has_a_layer``: add it
to ``LAYERS`` below.  Failure messages name the importing file, the line and the imported
module; each test prints all its violations at once.
"""

from __future__ import annotations

import ast
import functools
import warnings
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = "cfframe"
PLUGIN_PREFIX = "cfframe_"

#: core module or package -> layer (lower = more basic); see the module docstring
LAYERS: dict[str, int] = {
    # 0: words and rules everything speaks
    "cfframe.errors": 0,
    "cfframe.units": 0,
    "cfframe.version": 0,
    "cfframe.hookspecs": 0,
    "cfframe.options": 0,
    # 1: the seams' contracts and the records they exchange
    "cfframe.interfaces": 1,
    "cfframe.records": 1,
    # 2: formulas and shared numerics, no machinery
    "cfframe.physics": 2,
    "cfframe.numerics": 2,
    "cfframe.exact": 2,
    # 3: machinery built on the contracts
    "cfframe.fields": 3,
    "cfframe.layout": 3,
    "cfframe.io": 3,
    "cfframe.registry": 3,
    "cfframe.progress": 3,
    "cfframe.diagnostics": 3,
    "cfframe.quadrupole": 3,
    "cfframe.stepping": 3,
    "cfframe.testing": 3,
    "cfframe.initial_data": 3,
    "cfframe.scenes": 3,
    # 4: a run and what is measured on it
    "cfframe.scene": 4,
    "cfframe.analyses": 4,
    "cfframe.evolve": 4,
    "cfframe.gw": 4,
    "cfframe.bench": 4,
    "cfframe.qe_bench": 4,
    # 5: drivers of many runs, command lines
    "cfframe.compare": 5,
    "cfframe.envelopes": 5,
    "cfframe.sweep": 5,
    "cfframe.cli": 5,
    # 6: the package face
    "cfframe": 6,
}


@dataclass(frozen=True)
class Import:
    source: str  # importing module
    path: str  # importing file, relative to the repository
    line: int
    target: str  # imported module (resolved; may be third-party)
    names: tuple[str, ...] = ()  # names taken by ``from target import ...``

    def where(self) -> str:
        return f"{self.path}:{self.line}"


@dataclass
class Tree:
    modules: dict[str, str]  # module name -> file path (relative)
    packages: set[str]  # module names that are packages (``__init__.py``)
    imports: list[Import]


def _module_name(rel: Path) -> tuple[str, bool]:
    parts = list(rel.with_suffix("").parts)
    if parts[0] == "plugins":
        parts = parts[1:]
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts = parts[:-1]
    return ".".join(parts), is_pkg


def _files() -> list[Path]:
    files = sorted((ROOT / CORE).rglob("*.py"))
    files += sorted((ROOT / "plugins").glob("*/**/*.py"))
    return [f for f in files if "__pycache__" not in f.parts]


def _resolve_relative(module: str, is_pkg: bool, level: int, name: str | None) -> str:
    base = module.split(".")
    if not is_pkg:
        base = base[:-1]  # a plain module's relative imports start at its package
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _statements(tree: ast.AST):
    """Every statement, at any depth (imports are statements: expressions are skipped)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        for name in ("body", "orelse", "finalbody", "handlers", "cases"):
            block = getattr(node, name, None)
            if isinstance(block, list):
                todo.extend(block)
        if isinstance(node, ast.stmt):
            yield node


def _collect(modules: dict[str, str], packages: set[str], source: str, rel: str,
             tree: ast.AST) -> list[Import]:
    out = []
    is_pkg = source in packages
    for node in _statements(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                out.append(Import(source, rel, node.lineno, alias.name))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _resolve_relative(source, is_pkg, node.level, node.module)
            else:
                base = node.module or ""
            names = tuple(a.name for a in node.names)
            plain = []
            for n in names:
                sub = f"{base}.{n}"
                if sub in modules:  # ``from pkg import submodule``
                    out.append(Import(source, rel, node.lineno, sub))
                else:
                    plain.append(n)
            if plain or not names:
                out.append(Import(source, rel, node.lineno, base, tuple(plain)))
    out.sort(key=lambda i: i.line)  # stable: in the file's order
    return out


@functools.cache
def _tree() -> Tree:
    modules: dict[str, str] = {}
    packages: set[str] = set()
    parsed = []
    for f in _files():
        rel = f.relative_to(ROOT)
        name, is_pkg = _module_name(rel)
        modules[name] = rel.as_posix()
        if is_pkg:
            packages.add(name)
        with warnings.catch_warnings():  # e.g. invalid escapes: not this test's business
            warnings.simplefilter("ignore")
            tree = ast.parse(f.read_bytes(), filename=str(f))
        parsed.append((name, rel.as_posix(), tree))
    imports = []
    for name, rel, tree in parsed:
        imports.extend(_collect(modules, packages, name, rel, tree))
    return Tree(modules, packages, imports)


def _top(name: str) -> str:
    return name.split(".")[0]


def _is_plugin(name: str) -> bool:
    return _top(name).startswith(PLUGIN_PREFIX)


def _is_internal(name: str) -> bool:
    return _top(name) == CORE or _is_plugin(name)


def layer_of(module: str) -> int | None:
    """The layer of a core module: its own entry, or its innermost listed package's."""
    if module in LAYERS:
        return LAYERS[module]
    parts = module.split(".")
    for k in range(len(parts) - 1, 1, -1):  # never fall back to the face "cfframe"
        key = ".".join(parts[:k])
        if key in LAYERS:
            return LAYERS[key]
    return None


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one node (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            for nxt in it:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, ())))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return sorted(out)


def _internal_edges(tree: Tree) -> list[tuple[Import, str]]:
    out = []
    for imp in tree.imports:
        if not _is_internal(imp.target):
            continue
        if imp.target in tree.modules and imp.target != imp.source:
            out.append((imp, imp.target))
    return out


def _report(title: str, lines: list[str]) -> str:
    return f"{len(lines)} {title}:\n  " + "\n  ".join(lines)


# ----------------------------------------------------------------------------------------
# the reader itself must see the house (no vacuous pass)
# ----------------------------------------------------------------------------------------
def test_the_reader_sees_the_whole_tree():
    tree = _tree()
    core = [m for m in tree.modules if _top(m) == CORE]
    plugins = {_top(m) for m in tree.modules if _is_plugin(m)}
    assert len(tree.modules) >= 90, sorted(tree.modules)
    assert len(core) >= 45, core
    assert len(plugins) >= 7, plugins
    assert len(tree.imports) >= 500, len(tree.imports)
    edges = _internal_edges(tree)
    assert len(edges) >= 200, len(edges)
    # function-level and relative imports are seen and resolved
    assert any(i.source == "cfframe.bench" and i.target == "cfframe.registry"
               for i in tree.imports)
    assert any(i.source == "cfframe" and i.target == "cfframe.registry" for i in tree.imports)
    assert any(i.source == "cfframe.evolve" and i.target == "cfframe.version"
               for i in tree.imports)


def test_the_cycle_detector_finds_a_cycle():
    assert strongly_connected({"a": {"b"}, "b": {"a"}}) == [["a", "b"]]
    assert strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [
        ["a", "b", "c"]]
    assert strongly_connected({"a": {"b"}, "b": set(), "c": {"a", "b"}}) == []


def test_relative_imports_resolve():
    modules = {"p": "", "p.q": "", "p.q.r": "", "p.s": ""}
    src = "from . import r\nfrom .. import s\nfrom ..s import x\ndef f():\n    import numpy\n"
    imps = _collect(modules, {"p", "p.q"}, "p.q.t", "p/q/t.py", ast.parse(src))
    assert [(i.target, i.line) for i in imps] == [("p.q.r", 1), ("p.s", 2), ("p.s", 3),
                                                  ("numpy", 5)]
    imps = _collect(modules, {"p", "p.q"}, "p.q", "p/q/__init__.py",
                    ast.parse("from . import r\nfrom .r import y\n"))
    assert [i.target for i in imps] == ["p.q.r", "p.q.r"]


def test_every_internal_import_names_a_module():
    tree = _tree()
    bad = [f"{i.where()}: {i.source} imports {i.target}, which is no module of the tree"
           for i in tree.imports if _is_internal(i.target) and i.target not in tree.modules]
    assert not bad, _report("imports of missing cfframe modules", bad)


# ----------------------------------------------------------------------------------------
# the rules
# ----------------------------------------------------------------------------------------
def test_core_never_imports_a_plugin():
    bad = [f"{i.where()}: {i.source} imports plugin module {i.target}"
           for i in _tree().imports if _top(i.source) == CORE and _is_plugin(i.target)]
    assert not bad, _report("imports of a plugin from the core (rule a)", bad)


def test_plugins_import_only_themselves_the_public_core_and_third_party():
    bad = []
    for i in _tree().imports:
        if not _is_plugin(i.source):
            continue
        own = _top(i.source)
        if _is_plugin(i.target) and _top(i.target) != own:
            bad.append(f"{i.where()}: plugin {own} imports another plugin: {i.target}")
        elif _top(i.target) == CORE:
            private = [p for p in i.target.split(".") if p.startswith("_")]
            names = [n for n in i.names if n.startswith("_") and not n.startswith("__")]
            if private:
                bad.append(f"{i.where()}: plugin {own} imports private core module "
                           f"{i.target}")
            elif names:
                bad.append(f"{i.where()}: plugin {own} imports private name(s) "
                           f"{', '.join(names)} from {i.target}")
    assert not bad, _report("imports a plugin may not make (rule b)", bad)


def test_no_import_cycles():
    tree = _tree()
    edges = _internal_edges(tree)
    graph: dict[str, set[str]] = {m: set() for m in tree.modules}
    for imp, mod in edges:
        graph[imp.source].add(mod)
    lines = []
    for comp in strongly_connected(graph):
        members = set(comp)
        lines.append("cycle among " + ", ".join(comp) + ":")
        for imp, mod in edges:
            if imp.source in members and mod in members:
                lines.append(f"    {imp.where()}: {imp.source} imports {mod}")
    assert not lines, _report("lines on import cycles (rule c)", lines)


def test_every_core_module_has_a_layer():
    missing = [f"{path}: core module {m} has no layer: add it (or its package) to LAYERS "
               "in tests/test_layers.py"
               for m, path in sorted(_tree().modules.items())
               if _top(m) == CORE and layer_of(m) is None]
    assert not missing, _report("core modules without a layer (rule d)", missing)


def test_no_arrow_runs_back_up():
    tree = _tree()
    bad = []
    for imp, mod in _internal_edges(tree):
        if _top(imp.source) != CORE or _top(mod) != CORE:
            continue
        src, dst = layer_of(imp.source), layer_of(mod)
        if src is None or dst is None:
            continue  # reported by test_every_core_module_has_a_layer
        if dst > src:
            bad.append(f"{imp.where()}: {imp.source} (layer {src}) imports {mod} "
                       f"(layer {dst})")
    assert not bad, _report("imports from a higher layer (rule d)", bad)


def test_every_layer_entry_names_a_module():
    modules = _tree().modules
    stale = [f"LAYERS names {key}, which is no module or package under cfframe/: remove it"
             for key in sorted(LAYERS)
             if key not in modules and not any(m.startswith(key + ".") for m in modules)]
    assert not stale, _report("stale entries in LAYERS", stale)
