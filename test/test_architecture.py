"""The architecture of docs/architecture.md, enforced: what each wing may import.

Two checks. Statically, every import statement of every module (function-level imports
included) is read from its source and held against the rules of :data:`ALLOWED`. Dynamically,
every core module is imported in a fresh interpreter in which ``rclpy`` and the message packages
are made unimportable; only ``*.nodes`` modules may need them. A third test keeps
``benchmarks/investigate.py`` on the public API (no private name of the library, no patching).
"""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import sim_plant
import tde_control

ROOT = Path(__file__).resolve().parent.parent
ROS = {"rclpy", "rcl_interfaces", "sensor_msgs", "std_msgs", "rosgraph_msgs", "diagnostic_msgs"}

# Wing -> the project modules it may import (prefix match on dotted names). Everything outside
# the project (numpy, yaml, mcap, rosbags, ...) is allowed except ROS, which only nodes import.
ALLOWED: dict[str, tuple[str, ...]] = {
    # AFONTSMC is model-based: its nominal model is the PUMA 560 dynamics (not the simulator).
    "tde_control.control": (
        "tde_control.control",
        "tde_control.errors",
        "tde_control.compiled",
        "sim_plant.puma560",
    ),
    "tde_control.bags": ("tde_control.bags", "tde_control.errors", "tde_control.__version__"),
    "tde_control.analysis": (
        "tde_control.analysis",
        "tde_control.bags",
        "tde_control.control",
        "tde_control.errors",
        "tde_control.__version__",
    ),
    "tde_control.experiments": (
        "tde_control.experiments",
        "tde_control.compiled",
        "tde_control.control",
        "tde_control.analysis",
        "tde_control.bags",
        "tde_control.errors",
        "sim_plant.puma560",
        "sim_plant.friction",
        "sim_plant.disturbance",
        "sim_plant.simulator",
        "sim_plant.batch",
        "sim_plant.plants",
        "sim_plant.sensor",
    ),
    "tde_control.nodes": (
        "tde_control.nodes",
        "tde_control.compiled",  # the kernels compiled in the background (issue 29)
        "tde_control.control",
        "tde_control.bags",
        "tde_control.errors",
        "tde_control.__version__",
    ),
    "sim_plant.nodes": (
        "sim_plant",
        "tde_control.compiled",
        "tde_control.nodes.common",
        "tde_control.nodes.wire",
        "tde_control.errors",
    ),
    "sim_plant": (
        "sim_plant",
        "tde_control.errors",
        "tde_control.compiled",
        "tde_control.control.registry",
        "tde_control.control.lag",  # the sensor's lag as a transfer (issue 32)
    ),
}
ROS_ALLOWED = ("tde_control.nodes", "sim_plant.nodes")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in (tde_control, sim_plant):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            spec = info.module_finder.find_spec(info.name, None)  # type: ignore[call-arg]
            out[info.name] = Path(spec.origin)
    return out


def _imports(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, dotted name) of every import in ``source``; ``from X import y`` gives ``X.y``."""
    package = module if is_package else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            found += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return found


def _wing(module: str) -> str | None:
    for wing in sorted(ALLOWED, key=len, reverse=True):
        if module == wing or module.startswith(wing + "."):
            return wing
    return None


def _inside(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _violations(module: str, source: str, where: str, is_package: bool = False) -> list[str]:
    """The imports of ``module`` (its ``source``, reported as ``where``) that break a rule."""
    wing = _wing(module)
    bad = []
    for line, name in _imports(source, module, is_package):
        root = name.split(".")[0]
        where_line = f"{where}:{line} imports {name}"
        if root in ROS and not _inside(module, ROS_ALLOWED):
            bad.append(f"{where_line} (ROS outside the nodes)")
        if wing is None or root not in ("tde_control", "sim_plant"):
            continue
        if name in ("tde_control.__version__", "tde_control.errors") or _inside(
            name,
            # the share directory and the held Ctrl-C: every wing
            (*ALLOWED[wing], "tde_control.share", "tde_control.sigint"),
        ):
            continue
        bad.append(f"{where_line} (not allowed from {wing})")
    return bad


def _import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (TYPE_CHECKING imports included: a circle of
    types is a circle of design too)."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        targets = set()
        for _, name in _imports(path.read_text(), module, path.name == "__init__.py"):
            while name and name not in modules:  # from X import y: the module X
                name = name.rpartition(".")[0]
            if name and name != module:
                targets.add(name)
        graph[module] = targets
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles between modules (a package's __init__ importing its own submodules
    and them importing their siblings is not one: edges into a package's own __init__ from
    inside it are left out)."""

    def inside(a: str, b: str) -> bool:
        return a.startswith(b + ".")

    found, state = [], {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if inside(node, nxt):
                continue
            if state.get(nxt) == "open":
                found.append([*path[path.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    return found


def test_no_import_circles() -> None:
    """No module imports one that imports it back, directly or through others (the controller
    node and its trajectory input once did)."""
    assert _circles(_import_graph()) == []


def test_the_circle_check_finds_a_circle() -> None:
    graph = {"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a"}, "p.d": {"p.d.e"}, "p.d.e": {"p.d"}}
    assert _circles(graph) == [["p.a", "p.b", "p.c", "p.a"]]


def test_every_module_belongs_to_a_wing_or_is_a_tool() -> None:
    tools = {"tde_control.cli", "tde_control.compiled", "tde_control.docgen", "tde_control.errors",
             "tde_control.share", "tde_control.sigint"}  # fmt: skip
    orphans = [m for m in _modules() if _wing(m) is None and m not in tools]
    assert orphans == []


def test_import_rules_of_docs_architecture() -> None:
    bad = [
        v
        for m, p in _modules().items()
        for v in _violations(m, p.read_text(), str(p.relative_to(ROOT)), p.name == "__init__.py")
    ]
    assert bad == [], "\n".join(bad)


@pytest.mark.parametrize(
    ("module", "source", "rule"),
    [
        ("tde_control.control.tde", "from tde_control.bags import bag_info\n", "not allowed"),
        ("tde_control.control.tde", "import rclpy\n", "ROS outside"),
        ("tde_control.bags.info", "from tde_control.control.laws import LAWS\n", "not allowed"),
        ("tde_control.analysis.runs", "from tde_control.nodes import demo\n", "not allowed"),
        ("tde_control.control.laws.pd", "from ..tde import x\n", None),  # relative, allowed
        ("tde_control.control.laws.pd", "from ...experiments import sim\n", "not allowed"),
    ],
)
def test_the_rules_catch_a_wrong_import(module: str, source: str, rule: str | None) -> None:
    found = _violations(module, source, "probe")
    if rule is None:
        assert found == []
    else:
        assert len(found) == 1 and rule in found[0], found


BLOCKER = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ROS:
            raise ImportError('blocked for the core-boundary test: ' + name)
        return None
sys.meta_path.insert(0, _Block())
import importlib
for name in sys.argv[1:]:
    importlib.import_module(name)
print('imported', len(sys.argv) - 1)
"""


def test_core_imports_without_rclpy() -> None:
    names = [m for m in _modules() if ".nodes" not in m]
    assert "sim_plant.puma560" in names
    assert "tde_control.control.trajectory" in names
    code = f"ROS = {sorted(ROS)!r}\n" + BLOCKER
    result = subprocess.run(
        [sys.executable, "-c", code, *names], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert f"imported {len(names)}" in result.stdout


def test_investigate_uses_only_public_names() -> None:
    """No ``from tde_control... import _x``, no ``obj._x`` on anything but ``self``, and no
    assignment to an attribute of an imported module (the old ``make_law`` patching)."""
    path = ROOT / "benchmarks" / "investigate.py"
    tree = ast.parse(path.read_text())
    modules = set()
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in (
            "tde_control",
            "sim_plant",
        ):
            bad += [f"line {node.lineno}: imports {a.name}" for a in node.names if a.name[0] == "_"]
        elif isinstance(node, ast.Import):
            modules.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, ast.Attribute) and node.attr.startswith("_"):
            owner = node.value
            if not (isinstance(owner, ast.Name) and owner.id == "self") and not (
                node.attr.startswith("__") and node.attr.endswith("__")
            ):
                bad.append(f"line {node.lineno}: private attribute {node.attr}")
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                if (
                    isinstance(target, ast.Attribute)
                    and isinstance(target.value, ast.Name)
                    and target.value.id in modules
                ):
                    bad.append(f"line {node.lineno}: assigns {target.value.id}.{target.attr}")
    assert bad == [], "\n".join(bad)


def test_docs_architecture_matches_the_tree() -> None:
    """Every module of the two packages is named in docs/architecture.md's tree, and every file
    that tree names exists (in the folder the tree puts it)."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    tree = text.split("```")[1]
    files = {
        p.relative_to(ROOT).as_posix()
        for pkg in ("tde_control", "sim_plant")
        for p in (ROOT / pkg).rglob("*.py")
        if p.name != "__init__.py"
    }
    named: set[str] = set()
    stack: list[tuple[int, str]] = []
    for line in tree.strip("\n").splitlines():
        indent = len(line) - len(line.lstrip())
        entry = line.split()[0]
        while stack and stack[-1][0] >= indent:
            stack.pop()
        base = "/".join(s for _, s in stack)
        if entry.endswith(".py"):
            named.add(f"{base}/{entry}" if base else entry)
        if entry.endswith("/"):
            stack.append((indent, entry.rstrip("/")))
    missing = sorted(f for f in files if f not in named)
    assert missing == [], f"not in docs/architecture.md: {missing}"
    absent = sorted(f for f in named if f not in files)
    assert absent == [], f"named in docs/architecture.md but not in the tree: {absent}"
