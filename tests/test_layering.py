"""The package's layers (issue 21): kernels <- model <- run <- study <- analysis <- cli.

Every import inside lsmstudy, at module level or inside a function, is read from the source
(an AST walk, so nothing is imported) and must point at the importer's own layer or one below
it. The root package (``lsmstudy/__init__.py``: the version constants and the lazy public API)
may be imported by any layer for its constants, and imports nothing at module level itself.
``lsmstudy/__main__.py`` (``python -m lsmstudy``) is the command line's, the top layer.
"""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "lsmstudy"
LAYERS = ["kernels", "model", "run", "study", "analysis", "cli"]


def layer_of(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "lsmstudy":
        return None
    if len(parts) == 1:
        return -1  # the root: constants only
    if parts[1] == "__main__":
        return LAYERS.index("cli")  # python -m lsmstudy runs the command line
    return LAYERS.index(parts[1])  # an unknown subpackage is an error of its own


def module_of(path: Path, pkg: Path) -> tuple[str, list[str]]:
    """The dotted name of a source file, and the package its relative imports start from."""
    parts = list(path.relative_to(pkg.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
        return ".".join(parts), parts
    return ".".join(parts), parts[:-1]


def imports(path: Path, pkg: Path = PKG) -> list[tuple[int, str, bool]]:
    """(line, absolute module, at module level) of every lsmstudy import in a source file."""
    tree = ast.parse(path.read_text())
    _, package = module_of(path, pkg)
    top = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # "from . import x" and "from lsmstudy import x": x may be a module of its own
            if node.module and mod != "lsmstudy":
                names = [mod]
            else:
                names = [f"{mod}.{a.name}" if a.name in LAYERS else mod for a in node.names]
            out += [(node.lineno, m, id(node) in top) for m in names if m.startswith("lsmstudy")]
        elif isinstance(node, ast.Import):
            out += [
                (node.lineno, a.name, id(node) in top)
                for a in node.names
                if a.name.startswith("lsmstudy")
            ]
    return out


def violations(pkg: Path = PKG) -> list[str]:
    bad = []
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg.parent)
        own = layer_of(module_of(path, pkg)[0])
        for line, mod, at_top in imports(path, pkg):
            target = layer_of(mod)
            if own == -1:
                if at_top:
                    bad.append(f"{rel}:{line}: the root imports {mod} at module level")
                continue
            if target is not None and target > own:
                bad.append(f"{rel}:{line}: {LAYERS[own]} imports {mod} ({LAYERS[target]})")
    return bad


def test_no_import_runs_upward():
    assert violations() == []


def test_every_module_is_in_a_layer():
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        assert rel.parts[0] in {"__init__.py", "__main__.py", *LAYERS}, rel


def test_the_checker_catches_an_upward_import(tmp_path):
    """The test fails on a tree with an import that runs upward: a kernel that reads the case
    schema, and a model module that runs a study, as the flat tree's dataset module did."""
    pkg = tmp_path / "lsmstudy"
    for sub in ("kernels", "model", "study"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "kernels" / "bonds.py").write_text("from ..model.case import SCHEMA\n")
    (pkg / "model" / "scene.py").write_text("def f():\n    from lsmstudy.study import runner\n")
    (pkg / "study" / "spec.py").write_text("from lsmstudy.model import scene\nfrom . import x\n")
    found = violations(pkg)
    assert len(found) == 2, found
    assert "kernels imports lsmstudy.model.case" in found[0]
    assert "model imports lsmstudy.study " in found[1]


def test_the_model_imports_no_numba_xarray_or_dask():
    """model/ is what a case builds: plain numpy, so that plan and the CLI stay light."""
    heavy = ("numba", "xarray", "dask", "distributed", "matplotlib")
    for path in sorted((PKG / "model").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in heavy, f"{path}: imports {name}"


def test_an_absolute_import_of_a_layer_from_the_root_is_caught(tmp_path):
    pkg = tmp_path / "lsmstudy"
    (pkg / "kernels").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "kernels" / "__init__.py").write_text("")
    (pkg / "kernels" / "bonds.py").write_text("from lsmstudy import analysis, __version__\n")
    found = violations(pkg)
    assert len(found) == 1 and "kernels imports lsmstudy.analysis" in found[0], found


@pytest.mark.parametrize("module", ["lsmstudy", "lsmstudy.model.case", "lsmstudy.kernels.state"])
def test_light_modules_load_without_numba(module):
    """The root, the case schema and the kernels' bundles load without numba, xarray or dask,
    so that the CLI's --help and plan start fast."""
    import subprocess
    import sys

    code = (
        f"import sys, {module}; "
        "heavy = [m for m in ('numba', 'xarray', 'dask', 'matplotlib') if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


# -- no circle inside a layer (issue 36) ------------------------------------------------------
def _module_files(pkg: Path) -> dict[str, Path]:
    return {module_of(p, pkg)[0]: p for p in sorted(pkg.rglob("*.py"))}


def import_graph(pkg: Path = PKG) -> dict[str, set[str]]:
    """{module: the lsmstudy modules it imports}, at module level or inside a function; a
    ``from package import name`` where the name is a module of its own points at that module.
    The root package (the version constants and the lazy public API) is left out."""
    files = _module_files(pkg)
    graph = {}
    for mod, path in files.items():
        _, package = module_of(path, pkg)
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for a in node.names:
                    sub = f"{target}.{a.name}"
                    out.add(sub if sub in files else target)
            elif isinstance(node, ast.Import):
                out.update(a.name for a in node.names)
        root = pkg.name
        graph[mod] = {m for m in out if m in files and m != root and m != mod}
    graph.pop(pkg.name, None)
    return graph


def circles(pkg: Path = PKG) -> list[list[str]]:
    """The import circles (strongly connected components of more than one module), each
    sorted, Tarjan's algorithm."""
    graph = import_graph(pkg)
    index, low, on, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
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
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    """No module imports, through any chain, one that imports it back: inside a layer too
    (spec and explore, the recorder and the simulation, jit and the cache were such circles)."""
    assert circles() == []


def test_the_checker_catches_a_circle_inside_a_layer(tmp_path):
    """A synthetic tree: three study modules in a ring (one import inside a function), and a
    pair in the kernels; two circles found, and a plain chain beside them is not one."""
    pkg = tmp_path / "lsmstudy"
    for sub in ("kernels", "study"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "study" / "a.py").write_text("from lsmstudy.study.b import f\n")
    (pkg / "study" / "b.py").write_text("def f():\n    from . import c\n")
    (pkg / "study" / "c.py").write_text("import lsmstudy.study.a\n")
    (pkg / "study" / "d.py").write_text("from lsmstudy.study import a\n")
    (pkg / "kernels" / "jit.py").write_text("from lsmstudy.kernels.cache import x\n")
    (pkg / "kernels" / "cache.py").write_text("def g():\n    from lsmstudy.kernels import jit\n")
    found = circles(pkg)
    assert found == [
        ["lsmstudy.kernels.cache", "lsmstudy.kernels.jit"],
        ["lsmstudy.study.a", "lsmstudy.study.b", "lsmstudy.study.c"],
    ], found
