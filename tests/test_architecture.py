"""The layers: core imports no method and no bench module; methods import only the core; no import cycle."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("trajopt", "baselines")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, module_level_only: bool) -> set[str]:
    """Modules of the project imported by a file (relative imports resolved)."""
    tree = ast.parse(path.read_text())
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    nodes = tree.body if module_level_only else list(ast.walk(tree))
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out |= {f"{mod}.{a.name}" for a in node.names}
    return {m for m in out if m.split(".")[0] in PACKAGES}


def _graph(module_level_only: bool) -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    modules = {_module_name(p): p for p in files}
    graph = {}
    for mod, path in modules.items():
        graph[mod] = {m for m in _imports(path, module_level_only) if m in modules and m != mod}
    return graph


def test_no_module_level_import_cycle():
    graph = _graph(module_level_only=True)
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def _layer(mod: str) -> str:
    if mod.startswith("trajopt.core") or mod == "trajopt":
        return "core"
    if mod.startswith("trajopt.planner"):
        return "planner"
    if mod.startswith("baselines"):
        return "baselines"
    if mod.startswith("trajopt.bench"):
        return "bench"
    return "cli"


ALLOWED = {"core": {"core"}, "planner": {"core", "planner"}, "baselines": {"core", "baselines"},
           "bench": {"core", "planner", "baselines", "bench"}, "cli": {"core", "planner", "baselines", "bench", "cli"}}


def test_layers_point_down_only():
    graph = _graph(module_level_only=False)  # function-level imports count too
    bad = [(m, n) for m, deps in graph.items() for n in deps if _layer(n) not in ALLOWED[_layer(m)]]
    assert not bad, bad


def test_core_never_imports_matplotlib():
    for path in (ROOT / "trajopt").rglob("*.py"):
        if _layer(_module_name(path)) in ("core", "planner"):
            assert "matplotlib" not in path.read_text(), path
