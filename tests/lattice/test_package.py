"""The lattice package's structure: its modules import each other without a cycle (counting
function-local and TYPE_CHECKING imports), never import vdanim.io (files live there), keep
no function-local imports, no module imports their private names, and vdanim.lattice still
exports its public names."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import vdanim.lattice

PACKAGE = Path(vdanim.lattice.__file__).parent
MODULES = {f"vdanim.lattice.{p.stem}": p for p in sorted(PACKAGE.glob("*.py"))
           if p.stem != "__init__"}


def _imports(path: Path) -> list[tuple[str, bool]]:
    """(module, inside a function) of every import in the file, ``from`` names included."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    local = {id(n) for f in ast.walk(tree) if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)
             for n in ast.walk(f)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        out += [(n, id(node) in local) for n in names]
    return out


def test_the_lattice_package_never_imports_io():
    found = [(m, name) for m, p in MODULES.items() for name, _ in _imports(p)
             if name == "vdanim.io" or name.startswith("vdanim.io.")]
    found += [("vdanim.lattice", name) for name, _ in _imports(PACKAGE / "__init__.py")
              if name.startswith("vdanim.io")]
    assert found == []


def test_no_private_name_crosses_modules():
    """Nothing in src/vdanim imports a leading-underscore name from a lattice module."""
    private = []
    for path in sorted(PACKAGE.parent.rglob("*.py")):
        for name, _ in _imports(path):
            mod, _, last = name.rpartition(".")
            if mod.startswith("vdanim.lattice") and last.startswith("_") and last != "__future__":
                private.append((path.name, name))
    assert private == []


def test_the_lattice_package_has_no_function_local_imports():
    local = [(m, name) for m, p in MODULES.items() for name, inside in _imports(p) if inside]
    assert local == []


def test_the_lattice_modules_import_each_other_without_a_cycle():
    graph = {m: {n for n, _ in _imports(p) if n in MODULES and n != m}
             for m, p in MODULES.items()}
    assert graph["vdanim.lattice.grid"] == set()                  # the bottom of the DAG
    assert "vdanim.lattice.model" in graph["vdanim.lattice.build"]
    order: list[str] = []
    state: dict[str, int] = {}

    def visit(m: str, path: tuple[str, ...]) -> None:
        assert state.get(m) != 1, "import cycle: " + " -> ".join(path + (m,))
        if state.get(m) == 2:
            return
        state[m] = 1
        for d in sorted(graph[m]):
            visit(d, path + (m,))
        state[m] = 2
        order.append(m)

    for m in sorted(graph):
        visit(m, ())
    assert len(order) == len(MODULES)


def test_vdanim_lattice_keeps_its_public_names_and_the_old_modules_are_gone():
    names = ["Lattice", "GridInfo", "build_lattice", "lattice_from_tetrahedra", "cell_weights",
             "compact_weights", "split_unrelated_bones", "nearest_bones", "skin_lattice",
             "lattice_rotations", "tet_volumes",
             "KUHN_CORNERS", "KUHN_PERMUTATIONS", "DEFAULT_RESOLUTION", "DEFAULT_DILATION",
             "DEFAULT_REFINE_ERROR", "DEFAULT_MAX_CELLS", "DEFAULT_MAX_INFLUENCES",
             "MAX_REFINE_LEVELS", "MAX_GRID_VOXELS", "WEIGHT_SOURCES", "BLENDS", "COPIES"]
    assert [n for n in names if not hasattr(vdanim.lattice, n)] == []
    assert sorted(vdanim.lattice.__all__) == sorted(names)
    for gone in ("vdanim.binding", "vdanim.lattice_skin"):          # no shims left
        assert importlib.util.find_spec(gone) is None
    # files are io's: the model has no save method, io has the savers and loaders
    assert not hasattr(vdanim.lattice.Lattice, "save")
    from vdanim.io import lattice_npz, tetgen

    assert callable(lattice_npz.save_lattice) and callable(lattice_npz.load_lattice)
    assert callable(tetgen.lattice_from_file)
