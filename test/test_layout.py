"""The package's layout keeps its rules (#21): layers in folders, no import circle (imports inside functions
counted), few function-local imports of the package's own modules, no oversized class or module, and one home
for the names of the nodes."""

from __future__ import annotations

import ast
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "adaptive_pendulum"


#: Modules allowed at the package's top level.
TOP = {"__init__", "__main__", "graph"}
MAX_LOCAL_IMPORTS = 10
MAX_CLASS_LINES = 250
MAX_MODULE_LINES = 450


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {module_name(p): p for p in PKG.rglob("*.py")}


def resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> list[str]:
    """The package modules an ImportFrom brings in (a name that is a submodule counts as that module)."""
    if node.level:
        base = mod.split(".") if is_pkg else mod.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if not target.startswith("adaptive_pendulum"):
        return []
    out = []
    for alias in node.names:
        sub = f"{target}.{alias.name}"
        out.append(sub if sub in MODULES else target)
    return out


def imports() -> dict[str, list[tuple[str, bool]]]:
    """module -> [(imported module, imported inside a function)]"""
    graph = {}
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text())
        top = {id(n) for n in tree.body}
        found = []
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                for t in resolve(mod, path.name == "__init__.py", node):
                    found.append((t, id(node) not in top and not _in_type_checking(tree, node)))
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("adaptive_pendulum"):
                        found.append((a.name, id(node) not in top))
        graph[mod] = found
    return graph


def _in_type_checking(tree, node) -> bool:
    for n in tree.body:
        if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test):
            if any(c is node for c in ast.walk(n)):
                return True
    return False


def test_at_most_three_modules_at_the_top_level():
    loose = sorted(p.stem for p in PKG.glob("*.py"))
    assert set(loose) <= TOP, f"modules outside a layer folder: {sorted(set(loose) - TOP)}"


def test_no_import_circle_counting_imports_inside_functions():
    graph = {m: sorted({t for t, _ in deps if t != m and t in MODULES}) for m, deps in imports().items()}
    # a package's __init__ that imports its own submodules is not a circle with them
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w.startswith(v + ".") :
                continue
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
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, f"import circles: {cycles}"


def test_few_function_local_imports_of_the_package():
    local = sorted(f"{m} -> {t}" for m, deps in imports().items() for t, inner in deps if inner)
    assert len(local) <= MAX_LOCAL_IMPORTS, f"{len(local)} function-local imports of the package:\n" + "\n".join(local)


def test_no_class_or_module_too_large():
    big = []
    for mod, path in MODULES.items():
        text = path.read_text()
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES:
            big.append(f"module {mod}: {n} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > MAX_CLASS_LINES:
                big.append(f"class {mod}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not big, "\n".join(big)


def test_no_private_rclpy_attributes():
    """The nodes use rclpy's public API only (no `node._subscriptions` and the like)."""
    hits = []
    for mod, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in {"_subscriptions", "_publishers", "_timers",
                                                                 "_services", "_clients", "_parameters"}:
                hits.append(f"{mod}:{node.lineno} .{node.attr}")
    assert not hits, hits


def test_node_names_are_defined_once_in_graph_py():
    """Every node's name string lives in graph.py; other modules import it."""
    names = {"trajectory_generator", "pendulum_plant", "pd_controller", "feedforward_controller", "mcap_recorder",
             "bag_player", "live_view"}
    hits = []
    for mod, path in MODULES.items():
        if mod == "adaptive_pendulum.graph":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
                hits.append(f"{mod}:{node.lineno} {node.value!r}")
    assert not hits, hits
