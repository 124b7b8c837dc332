"""An audit of the package's architecture, read from its source with :mod:`ast` (nothing is imported). Prints
four reports and their counts; asserts nothing.

- Functions with more than ``--max-positional`` (6) positional parameters: positional-only plus
  positional-or-keyword, ``self``/``cls`` not counted, keyword-only parameters (after ``*``) not counted.
  Excluded: the numba kernels (functions decorated with numba's ``njit``/``jit``, and every function in a
  kernel file: one whose name ends in ``_kernels.py``, such as ``method/_render_kernels.py``) and the
  trajectory functions of ``trajectories/original.py`` (their parameters are the trajectory file's own
  arguments).
- The module import graph: every import of a ``text2room`` module, at the top of a file or inside a
  function, ``TYPE_CHECKING`` blocks included; and its cycles (strongly connected components of more than
  one module, or a module that imports itself).
- The floors (``FLOORS``, docs/architecture.md): each module's floor, from 0 (the bottom: camera, mesh, geometry,
  errors, registry, the private helpers and kernels at the package's top) to 6 (the front ends); every arrow
  from a module to one on a higher floor ("back up"), an arrow within one top-level package not counted; and
  the arrows through the plug-in registries, which the config follows by name (``registered("fusion method")``
  in ``config/sections.py`` reaches ``text2room.registries`` by name: no import, so not in the graph
  above). An upward arrow that
  is an import, not such a look-up, is flagged ``<- an import``. Also the arrows between two packages of one
  floor, and the modules no floor covers.
- Source files longer than ``--max-lines`` (450) lines.

    python bench/architecture.py                 # the tree beside this script
    python bench/architecture.py --src DIR       # another copy of src/text2room
    python bench/architecture.py --edges         # also print every import arrow
"""

from __future__ import annotations

import argparse
import ast
import re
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


def import_sites(tree: ast.Module, this: str, is_package: bool, known: set[str]) -> list[tuple[str, int, str]]:
    """``(target module, line, where)`` of every import of a ``text2room`` module in ``tree`` (module ``this``);
    ``where``: 'top' (run on import), 'function' (inside a function: run when it is called) or 'type-checking'
    (an ``if TYPE_CHECKING:`` block). ``from a import b`` is an arrow to ``a.b`` when that is a module, else to
    ``a``."""
    sites: list[tuple[str, int, str]] = []
    base_parts = this.split(".") if is_package else this.split(".")[:-1]

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            inner = where
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                inner = "function" if where == "top" else where
            elif isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                for grand in child.body:
                    visit_one(grand, "type-checking")
                for grand in child.orelse:
                    visit_one(grand, where)
                continue
            visit_one(child, inner)

    def visit_one(node: ast.AST, where: str) -> None:
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == PACKAGE:
                    sites.append((nearest_module(alias.name, known), node.lineno, where))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join([*parts, *([node.module] if node.module else [])])
            else:
                base = node.module or ""
            if base.split(".")[0] == PACKAGE:
                for alias in node.names:
                    full = f"{base}.{alias.name}"
                    sites.append((full if full in known else nearest_module(base, known), node.lineno, where))
        visit(node, where)

    visit(tree, "top")
    return [(t, line, where) for t, line, where in sites if t and t != this]


def imported_modules(tree: ast.Module, this: str, is_package: bool, known: set[str]) -> set[str]:
    """The ``text2room`` modules that ``tree`` (module ``this``) imports anywhere in its body (:func:`import_sites`)."""
    return {target for target, _, _ in import_sites(tree, this, is_package, known)}


def registry_lookups(tree: ast.Module, known: set[str]) -> list[tuple[str, int, str]]:
    """``(module, line, call)`` of the registry module looked up by name in ``tree``: the first call of a
    :data:`REGISTRY_CALLS` function whose first argument is a string (``registered("fusion method")`` ->
    :data:`REGISTRY_MODULE`). One arrow per module that looks registries up, however many it looks up."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or not node.args:
            continue
        name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
        first = node.args[0]
        if name in REGISTRY_CALLS and isinstance(first, ast.Constant) and isinstance(first.value, str):
            target = nearest_module(REGISTRY_MODULE, known)
            if target:
                return [(target, node.lineno, f'{name}("{first.value}") and the like')]
    return []


FLOORS = {
    0: ("the bottom", ("camera", "mesh", "geometry", "errors", "registry", "progress", "_files", "_o3d")),
    1: ("settings and poses", ("config", "trajectories")),
    2: ("the method and the models", ("method", "models")),
    3: ("what uses the method", ("synthetic", "exports", "evaluate")),
    4: ("a run", ("run",)),
    5: ("the Python API", ("api", "registries")),
    6: ("the front ends", ("batch", "cli", "__main__", "")),
}
"""Floor -> (its name, the top-level modules and packages on it; "" is the package's ``__init__``, which
re-exports). A private top-level module of numba kernels (``_kernels``, ``_mesh_kernels``, ``_numba``, ...) is
on floor 0 too. An import may point down a floor or stay on its own, never up: see docs/architecture.md."""
REGISTRY_CALLS = {"registered"}
"""Functions whose call ``registered("<registry>", ...)`` looks a registry up by name (config/fields.py)."""
REGISTRY_MODULE = f"{PACKAGE}.registries"
"""The module those look-ups import by name (config/fields.py's ``REGISTRIES_MODULE``)."""


def floor_of(module: str) -> int | None:
    """The floor of ``module`` (a dotted name in the package) by its top-level module or package (:data:`FLOORS`);
    None: no floor holds it."""
    rest = module.removeprefix(PACKAGE).removeprefix(".")
    top = rest.split(".")[0]
    for floor, (_, tops) in FLOORS.items():
        if top in tops:
            return floor
    if "." not in rest and re.fullmatch(r"_\w*(kernels|numba)", top):
        return 0
    return None


def package_of(module: str) -> str:
    """The top-level module or package of ``module`` (``text2room.method.fusion.mesh`` -> ``text2room.method``)."""
    parts = module.split(".")
    return ".".join(parts[:2])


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


def print_floors(trees: dict, names: dict, known: set[str], edges: list[tuple[str, str]],
                 sites: dict[tuple[str, str], list[tuple[int, str]]]) -> None:
    """Print the floors report (see the module's docstring)."""
    floors = {m: floor_of(m) for m in sorted(known)}
    print("\n== floors (an import may point down or stay on its floor; an arrow within one package is not counted)")
    for floor, (title, _) in FLOORS.items():
        members = sorted({package_of(m) for m, f in floors.items() if f == floor})
        count = sum(1 for f in floors.values() if f == floor)
        shown = ["__init__" if m == PACKAGE else m.removeprefix(f"{PACKAGE}.") for m in members]
        print(f"  {floor}  {title} ({count} module{'s' * (count != 1)}): " + ", ".join(shown))
    homeless = [m for m, f in floors.items() if f is None]
    print("modules on no floor: " + (", ".join(homeless) if homeless else "none"))

    lookups = sorted((names[path], target, line, call) for path, tree in trees.items()
                     for target, line, call in registry_lookups(tree, known))
    up: list[tuple[int, int, str, str, str]] = []  # (from floor, to floor, a, b, how)
    side: list[tuple[int, str, str]] = []
    for a, b in edges:
        fa, fb = floors[a], floors[b]
        if fa is None or fb is None or package_of(a) == package_of(b):
            continue
        how = ", ".join(f"line {line}" + ("" if where == "top" else f" ({where})")
                        for line, where in sorted(sites[a, b]))
        if fb > fa:
            up.append((fa, fb, a, b, f"import at {how}  <- an import"))
        elif fb == fa:
            side.append((fa, a, b))
    for a, b, line, call in lookups:
        fa, fb = floors[a], floors[b]
        if fa is not None and fb is not None and fb > fa and package_of(a) != package_of(b):
            up.append((fa, fb, a, b, f"registry, line {line}: {call}"))
    print("arrows back up a floor (from floor -> to floor):")
    for fa, fb, a, b, how in sorted(up):
        print(f"  {fa} -> {fb}  {a} -> {b}   {how}")
    not_registry = sum(1 for *_, how in up if not how.startswith("registry"))
    print(f"count: {len(up)} ({not_registry} an import, {len(up) - not_registry} through a registry)")
    print("arrows between two packages of one floor:")
    for floor, a, b in sorted(side):
        print(f"  {floor}  {a} -> {b}")
    print(f"count: {len(side)}")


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
    sites: dict[tuple[str, str], list[tuple[int, str]]] = defaultdict(list)  # (a, b) -> [(line, where)]
    for path, tree in trees.items():
        this = names[path]
        graph[this] |= set()
        for target, line, where in import_sites(tree, this, path.name == "__init__.py", known):
            graph[this].add(target)
            sites[this, target].append((line, where))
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

    print_floors(trees, names, known, edges, sites)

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
