"""The package's import graph: no module imports another that imports it back, at any
depth (a function-level import counts as much as a top-level one)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, modules: set[str]) -> set[str]:
    """The pushaff modules `path` imports, wherever in the file the import stands."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found |= {n for n in names if n in modules}
    return found


def graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in (ROOT / "pushaff").rglob("*.py")}
    mods = set(files)
    return {m: imports(p, mods) - {m} for m, p in files.items()}


def cycles(g: dict[str, set[str]]) -> set[frozenset]:
    """Each strongly connected set of two or more modules (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), set()

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.add(frozenset(comp))

    for v in g:
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_sees_a_function_level_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == {
        frozenset({"a", "b", "c"})}
    assert cycles({"a": {"b"}, "b": set()}) == set()


def test_no_import_cycle_in_pushaff():
    assert cycles(graph()) == set()


# The packages from the bottom layer up (docs/design.md draws them): a module may
# import its own package and those below it, never one above.
LAYERS = ["core", "objects", "dynamics", "perception", "data", "estimation", "planning", "sim",
          "rig", "hardware", "agent", "logs", "envs"]


def package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def upward_imports(g: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Each import of a higher layer (a module outside the layers is itself an error)."""
    rank = {p: i for i, p in enumerate(LAYERS)}
    bad = []
    for a, targets in g.items():
        if package(a) == "":
            continue  # pushaff/__init__: registers the config resolvers, imports lazily
        for b in targets:
            pa, pb = package(a), package(b)
            if pa not in rank or pb not in rank or rank[pb] > rank[pa]:
                bad.append((a, b))
    return sorted(bad)


def test_layer_check_sees_an_upward_import():
    g = {"pushaff.core.errors": {"pushaff.objects.shape"}, "pushaff.objects.shape": set(),
         "pushaff.agent.build": {"pushaff.core.errors"}, "pushaff.stray": set()}
    assert upward_imports(g) == [("pushaff.core.errors", "pushaff.objects.shape")]
    assert upward_imports({"pushaff.stray": {"pushaff.core.errors"}}) == [
        ("pushaff.stray", "pushaff.core.errors")]


def test_every_module_in_a_layered_package_and_no_import_goes_up():
    flat = [m for m in graph() if m.count(".") == 1 and package(m) not in LAYERS]
    assert flat == []
    assert upward_imports(graph()) == []


# No module reaches into another's private names (docs/design.md): an underscore
# name is its own module's business. Tests may; the project's code packages may not.
CODE_PACKAGES = ("pushaff", "datagen", "training", "evaluation")


def private_reaches(name: str, source: str, modules: set[str]) -> list[str]:
    """`from M import _x`, and `M._x` through a name bound to M, where M is one of
    `modules` other than `name` itself (dunder names are not private)."""
    def private(n: str) -> bool:
        return n.startswith("_") and not (n.startswith("__") and n.endswith("__"))

    tree, bound, bad = ast.parse(source), {}, []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.asname:
                    bound[a.asname] = a.name
                else:
                    top = a.name.split(".")[0]
                    bound[top] = top
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                if node.module in modules and node.module != name and private(a.name):
                    bad.append(f"{name}: from {node.module} import {a.name}")
                if f"{node.module}.{a.name}" in modules:
                    bound[a.asname or a.name] = f"{node.module}.{a.name}"
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and private(node.attr)):
            continue
        chain, v = [], node.value
        while isinstance(v, ast.Attribute):
            chain.insert(0, v.attr)
            v = v.value
        if isinstance(v, ast.Name) and v.id in bound:
            target = ".".join([bound[v.id], *chain])
            if target in modules and target != name:
                bad.append(f"{name}: {target}.{node.attr}")
    return bad


def test_private_check_sees_imports_and_attributes():
    mods = {"pushaff.a", "pushaff.b", "pushaff"}
    src = ("from pushaff.b import _x, y, __version__\nimport pushaff.b as bb\n"
           "from pushaff import b\nimport pushaff\nbb._y\nb._z\npushaff.b._w\nself._ok\n"
           "b.__name__\n")
    assert private_reaches("pushaff.a", src, mods) == [
        "pushaff.a: from pushaff.b import _x", "pushaff.a: pushaff.b._y", "pushaff.a: pushaff.b._z",
        "pushaff.a: pushaff.b._w"]
    assert private_reaches("pushaff.b", "from pushaff.b import _x\n", mods) == []


def test_no_module_reaches_another_modules_private_names():
    files = {module_name(p): p for pkg in CODE_PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    bad = [b for m, p in sorted(files.items())
           for b in private_reaches(m, p.read_text(), set(files))]
    assert bad == []
