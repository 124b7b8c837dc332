"""An audit of the package's architecture, read from its source with :mod:`ast` (nothing is imported). Prints
three lists and their counts; asserts nothing.

- Functions with more than ``--max-positional`` (6) positional parameters: positional-only plus
  positional-or-keyword, ``self``/``cls`` not counted, keyword-only parameters (after ``*``) not counted.
  Excluded: the numba kernels (functions decorated with numba's ``njit``/``jit``, and every function in a
  kernel file: one whose name ends in ``_kernels.py``, such as ``method/_render_kernels.py``) and the
  trajectory functions of ``trajectories/original.py`` (their parameters are the trajectory file's own
  arguments).
- The module import graph: every import of a ``text2room`` module, at the top of a file or inside a
  function, ``TYPE_CHECKING`` blocks included; and its cycles (strongly connected components of more than
  one module, or a module that imports itself).
- Source files longer than ``--max-lines`` (450) lines.

    python bench/architecture.py                 # the tree beside this script
    python bench/architecture.py --src DIR       # another copy of src/text2room
    python bench/architecture.py --edges         # also print every import arrow
"""

from __future__ import annotations

import argparse
import ast
from collections import defaultdict
from pathlib import Path

PACKAGE = "text2room"
KERNEL_SUFFIX = "_kernels.py"  # a kernel file: _kernels.py, _render_kernels.py, _laplace_kernels.py, ...
TRAJECTORY_FILE = Path("trajectories") / "original.py"


def module_name(path: Path, root: Path) -> str:
    """The dotted module name of ``path`` inside the package folder ``root`` (``__init__`` is the package)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([PACKAGE, *parts])


def is_numba_decorated(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """Whether one of the function's decorators is numba's ``njit``/``jit`` (bare, called or attribute)."""
    for dec in node.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in {"njit", "jit"}:
            return True
    return False


def positional_count(node: ast.FunctionDef | ast.AsyncFunctionDef, in_class: bool) -> int:
    """Positional-only + positional-or-keyword parameters, less a leading ``self``/``cls`` of a method."""
    params = [*node.args.posonlyargs, *node.args.args]
    if in_class and params and params[0].arg in {"self", "cls"}:
        params = params[1:]
    return len(params)


def wide_functions(tree: ast.Module, rel: Path, limit: int) -> list[tuple[int, str, int]]:
    """``(line, qualified name, positional count)`` of every function in ``tree`` over ``limit``."""
    if rel.name.endswith(KERNEL_SUFFIX):
        return []
    out: list[tuple[int, str, int]] = []

    def visit(node: ast.AST, prefix: str, in_class: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.", True)
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                qual = f"{prefix}{child.name}"
                count = positional_count(child, in_class)
                excluded = is_numba_decorated(child) or (rel == TRAJECTORY_FILE and not in_class)
                if count > limit and not excluded:
                    out.append((child.lineno, qual, count))
                visit(child, f"{qual}.<locals>.", False)
            else:
                visit(child, prefix, in_class)

    visit(tree, "", False)
    return out


def imported_modules(tree: ast.Module, this: str, is_package: bool, known: set[str]) -> set[str]:
    """The ``text2room`` modules that ``tree`` (module ``this``) imports anywhere in its body.

    ``from a import b`` counts as an arrow to ``a.b`` when that is a module, else to ``a``."""
    targets: set[str] = set()
    base_parts = this.split(".") if is_package else this.split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == PACKAGE:
                    targets.add(nearest_module(alias.name, known))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join([*parts, *([node.module] if node.module else [])])
            else:
                base = node.module or ""
            if base.split(".")[0] != PACKAGE:
                continue
            for alias in node.names:
                full = f"{base}.{alias.name}"
                targets.add(full if full in known else nearest_module(base, known))
    targets.discard(this)
    return {t for t in targets if t}


def nearest_module(name: str, known: set[str]) -> str:
    """``name`` or its longest prefix that is a module of the package."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in known:
            return candidate
        parts = parts[:-1]
    return ""


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of ``graph`` with more than one node, each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = [0]

    def connect(v: str) -> None:  # recursion depth is bounded by the module count (under 100)
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return sorted(components)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--src", type=Path, default=Path(__file__).resolve().parent.parent / "src" / PACKAGE,
                        help="the package folder to read (default: this tree's src/text2room)")
    parser.add_argument("--max-positional", type=int, default=6)
    parser.add_argument("--max-lines", type=int, default=450)
    parser.add_argument("--edges", action="store_true", help="print every import arrow")
    args = parser.parse_args()
    root: Path = args.src
    files = sorted(root.rglob("*.py"))
    trees = {path: ast.parse(path.read_text(encoding="utf-8"), filename=str(path)) for path in files}
    names = {path: module_name(path, root) for path in files}
    known = set(names.values())

    wide: list[tuple[str, int, str, int]] = []
    for path, tree in trees.items():
        rel = path.relative_to(root)
        wide += [(str(rel), line, qual, n) for line, qual, n in wide_functions(tree, rel, args.max_positional)]
    print(f"== functions with more than {args.max_positional} positional parameters "
          "(numba kernels and original.py's trajectory functions excluded)")
    for rel, line, qual, n in sorted(wide):
        print(f"  {n:3d}  {rel}:{line}  {qual}")
    print(f"count: {len(wide)}")

    graph: dict[str, set[str]] = defaultdict(set)
    for path, tree in trees.items():
        this = names[path]
        graph[this] |= imported_modules(tree, this, path.name == "__init__.py", known)
    edges = sorted((a, b) for a, targets in graph.items() for b in targets)
    print(f"\n== import graph: {len(known)} modules, {len(edges)} arrows (every import of a {PACKAGE} module)")
    if args.edges:
        for a, b in edges:
            print(f"  {a} -> {b}")
    cycles = strongly_connected(graph)
    print("cycles (strongly connected components):")
    for comp in cycles:
        inner = sorted((a, b) for a, b in edges if a in comp and b in comp)
        print(f"  {len(comp)} modules: " + ", ".join(comp))
        for a, b in inner:
            print(f"      {a} -> {b}")
    print(f"count: {len(cycles)}")

    long_files = sorted(
        (n, str(path.relative_to(root))) for path in files
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > args.max_lines
    )
    print(f"\n== source files over {args.max_lines} lines")
    for n, rel in sorted(long_files, reverse=True):
        print(f"  {n:5d}  {rel}")
    print(f"count: {len(long_files)}")


if __name__ == "__main__":
    main()
