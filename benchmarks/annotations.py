"""Type-annotation coverage: the share of function arguments that carry an annotation, of
public functions that declare a return type, and of `cfg` arguments annotated, per package.

    python benchmarks/annotations.py                 # pushaff/ per package, then the others
    python benchmarks/annotations.py pushaff/core    # any directories or files

An argument is any positional, keyword-only, *args or **kwargs parameter except the first
parameter (self/cls) of a method that is not a staticmethod. A function is public when its
name and the names of the classes around it have no leading underscore (dunders such as
__init__ count as public: they are the class's interface); nested functions are skipped.
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_TREES = ("pushaff", "evaluation", "datagen", "training")


@dataclass
class Counts:
    args: int = 0
    args_annotated: int = 0
    public: int = 0
    public_returns: int = 0
    cfg: int = 0
    cfg_annotated: int = 0

    def add(self, other: Counts) -> None:
        self.args += other.args
        self.args_annotated += other.args_annotated
        self.public += other.public
        self.public_returns += other.public_returns
        self.cfg += other.cfg
        self.cfg_annotated += other.cfg_annotated


def _is_public(name: str) -> bool:
    return not name.startswith("_") or (name.startswith("__") and name.endswith("__"))


def _is_static(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    return any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in node.decorator_list)


def _arguments(node: ast.FunctionDef | ast.AsyncFunctionDef, in_class: bool) -> list[ast.arg]:
    a = node.args
    positional = a.posonlyargs + a.args
    if in_class and not _is_static(node) and positional:
        positional = positional[1:]
    extra = [x for x in (a.vararg, a.kwarg) if x is not None]
    return positional + a.kwonlyargs + extra


def _count_function(node: ast.FunctionDef | ast.AsyncFunctionDef, in_class: bool,
                    public_scope: bool, counts: Counts) -> None:
    args = _arguments(node, in_class)
    counts.args += len(args)
    counts.args_annotated += sum(x.annotation is not None for x in args)
    cfgs = [x for x in args if x.arg == "cfg"]
    counts.cfg += len(cfgs)
    counts.cfg_annotated += sum(x.annotation is not None for x in cfgs)
    if public_scope and _is_public(node.name):
        counts.public += 1
        counts.public_returns += node.returns is not None


def _walk(body: list[ast.stmt], in_class: bool, public_scope: bool, counts: Counts) -> None:
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            _count_function(node, in_class, public_scope, counts)
        elif isinstance(node, ast.ClassDef):
            _walk(node.body, True, public_scope and _is_public(node.name), counts)
        elif isinstance(node, (ast.If, ast.Try)):
            # definitions under `if TYPE_CHECKING:` / try-import fallbacks are module level
            for part in (node.body, getattr(node, "orelse", []), getattr(node, "finalbody", [])):
                _walk(part, in_class, public_scope, counts)


def count_file(path: Path) -> Counts:
    counts = Counts()
    _walk(ast.parse(path.read_text(), filename=str(path)).body, False, True, counts)
    return counts


def count_tree(path: Path) -> Counts:
    total = Counts()
    files = [path] if path.is_file() else sorted(path.rglob("*.py"))
    for f in files:
        total.add(count_file(f))
    return total


def _pct(n: int, d: int) -> str:
    return f"{100.0 * n / d:5.1f}" if d else "    -"


def _row(name: str, c: Counts) -> str:
    return (f"{name:<28} {c.args_annotated:>5}/{c.args:<5} {_pct(c.args_annotated, c.args)} %"
            f"   {c.public_returns:>4}/{c.public:<4} {_pct(c.public_returns, c.public)} %"
            f"   {c.cfg_annotated:>3}/{c.cfg:<3} {_pct(c.cfg_annotated, c.cfg)} %")


def _default_rows() -> list[tuple[str, Path]]:
    pkg = ROOT / "pushaff"
    subpackages = sorted(p for p in pkg.iterdir() if p.is_dir() and (p / "__init__.py").exists())
    rows = [(f"pushaff/{p.name}", p) for p in subpackages]
    rows += [(f"pushaff/{p.name}", p) for p in sorted(pkg.glob("*.py"))]
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", help="directories or files (default: the packages)")
    paths = parser.parse_args(argv).paths
    print(f"{'':<28} {'annotated arguments':>19}   {'public returns':>16}   {'cfg annotated':>13}")
    if paths:
        for p in paths:
            print(_row(p, count_tree(Path(p))))
        return 0
    for name, path in _default_rows():
        print(_row(name, count_tree(path)))
    print("-" * 90)
    for tree in DEFAULT_TREES:
        print(_row(f"{tree}/ (all)", count_tree(ROOT / tree)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
