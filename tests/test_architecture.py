"""The layers of docs/architecture.md, checked on the code: the import graph of vdanim's
modules (drawn with ``ast``, function-local imports counted, ``if TYPE_CHECKING:`` blocks not:
they never run) has no cycle, no layer imports one above it, the model never imports io, and
the few function-local imports left each say why in a comment."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = SRC / "vdanim"

#: module → layer, by the first match of a prefix (longest first)
LAYERS = {
    "vdanim": "base", "vdanim.errors": "base", "vdanim.tolerances": "base",
    "vdanim.interrupt": "base", "vdanim.atomic": "base",
    "vdanim.rotations": "math", "vdanim.kinematics": "math", "vdanim.skinning": "math",
    "vdanim.camera": "math", "vdanim.raycast": "math",
    "vdanim.render": "render",
    "vdanim.skeleton": "model", "vdanim.pose": "model", "vdanim.character": "model",
    "vdanim.lattice": "model", "vdanim.binding": "model", "vdanim.lattice_skin": "model",
    "vdanim.rig": "model", "vdanim.sketch": "model", "vdanim.camerapath": "model",
    "vdanim.animation": "model",
    "vdanim.ik": "algorithms", "vdanim.dffd": "algorithms",
    "vdanim.posing": "algorithms", "vdanim.deform": "algorithms", "vdanim.stages": "algorithms",
    "vdanim.silhouette": "algorithms",
    "vdanim.vdd": "algorithms", "vdanim.blending": "algorithms",
    "vdanim.viewsphere": "algorithms", "vdanim.sharpening": "math", "vdanim.timeline": "algorithms",
    "vdanim.export": "app",
    "vdanim.io": "io",
    "vdanim.project": "app", "vdanim.cli": "app", "vdanim.demo": "app", "vdanim.editor": "app",
    "vdanim.__main__": "app",
}
#: what each layer may import (render beside math; io beside the model, imported by the app)
ALLOWED = {
    "base": {"base"},
    "math": {"base", "math"},
    "render": {"base", "math", "render"},
    "model": {"base", "math", "model"},
    "algorithms": {"base", "math", "model", "algorithms"},
    "io": {"base", "math", "model", "io"},
    "app": {"base", "math", "render", "model", "algorithms", "io", "app"},
}
#: function-local imports allowed in all (each with its reason in a comment)
MAX_LOCAL_IMPORTS = 20


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _layer(module: str) -> str:
    best = max((k for k in LAYERS if module == k or module.startswith(k + ".")), key=len)
    return LAYERS[best]


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(module: str, path: Path, known: set[str]):
    """(target module, line, function-local?) of every runtime import of vdanim modules."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []

    def visit(node: ast.AST, local: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for c in child.orelse:
                    visit(c, local)
                continue
            inner = local or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                names = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    up = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join(up + ([base] if base else []))
                names = [f"{base}.{a.name}" for a in child.names] + [base]
            else:
                visit(child, inner)
                continue
            # `from pkg import sub` imports the submodule; `from pkg import name` the package
            targets = {n for n in names if n in known and n != module}
            subs = {n for n in targets if n.rpartition(".")[0] in names}
            targets = subs or targets
            for t in targets:
                out.append((t, child.lineno, local))

    visit(tree, False)
    return out


@pytest.fixture(scope="module")
def graph():
    mods = _modules()
    known = set(mods)
    edges = defaultdict(set)
    local = []
    for m, p in mods.items():
        for t, line, is_local in _imports(m, p, known):
            edges[m].add(t)
            if is_local:
                local.append((m, p, line, t))
    return mods, edges, local


def _cycles(nodes, edges) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                strong(w)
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
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(nodes):
        if v not in index:
            strong(v)
    return out


def test_every_module_has_a_layer(graph):
    mods, _, _ = graph
    for m in mods:
        assert _layer(m) in ALLOWED, m


def test_no_import_cycle_counting_function_local_imports(graph):
    mods, edges, _ = graph
    assert _cycles(mods, edges) == []


def test_no_layer_imports_one_above_it(graph):
    mods, edges, _ = graph
    bad = sorted(f"{m} ({_layer(m)}) imports {t} ({_layer(t)})"
                 for m in mods for t in edges[m] if _layer(t) not in ALLOWED[_layer(m)])
    assert bad == []


def test_the_model_never_imports_io(graph):
    mods, edges, _ = graph
    model = [m for m in mods if _layer(m) in ("base", "math", "model", "render")]
    assert [(m, t) for m in model for t in edges[m] if _layer(t) == "io"] == []


def test_few_function_local_imports_each_with_its_reason(graph):
    _, _, local = graph
    assert len(local) < MAX_LOCAL_IMPORTS, [f"{m}:{line}" for m, _, line, _ in local]
    for m, path, line, target in local:
        lines = path.read_text().splitlines()
        said = "#" in lines[line - 1] or lines[line - 2].strip().startswith("#")
        assert said, f"{m}:{line} imports {target} inside a function without saying why"


def test_the_checker_sees_cycles_and_local_imports(tmp_path):
    """The graph code itself: a function-local import closing a cycle is found."""
    a = tmp_path / "a.py"
    a.write_text("import b\n")
    b = tmp_path / "b.py"
    b.write_text("def f():\n    import a\n")
    known = {"a", "b"}
    edges = defaultdict(set)
    for m, p in (("a", a), ("b", b)):
        for t, _, _ in _imports(m, p, known):
            edges[m].add(t)
    assert _cycles(known, edges) == [["a", "b"]]
    assert [x[2] for x in _imports("b", b, known)] == [True]


#: a module longer than this holds more than one room (issue 9): split it
MAX_MODULE_LINES = 600


def test_no_module_over_600_lines():
    long = {str(p.relative_to(SRC)): n for p in PKG.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"
