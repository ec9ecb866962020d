"""The package's modules import one another without a cycle, and each stays short.

The import graph is built from the source: every ``import slip_ros...`` and ``from ...
import`` counts, those inside functions too (relative imports resolved); importing a
module also runs the ``__init__`` of each package above it that the importer is not in;
a package's ``__init__`` imports are edges from the package, and so are the names it
exports lazily (``lazy_exports(__name__, {name: module})``).  Then every module is
imported (those needing ROS are skipped without rclpy).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "slip_ros"
#: the most lines a module of the package may have
MAX_LINES = 500
#: whether ROS 2's Python side is here; without it the modules needing it are skipped
ROS = importlib.util.find_spec("rclpy") is not None
#: the ROS 2 packages the modules import, besides the message packages (*_msgs, *_interfaces)
ROS_ROOTS = {"rclpy", "rosidl_runtime_py", "launch", "launch_ros", "ament_index_python"}


def _modules() -> dict[str, Path]:
    """Module name -> file, every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _lazy_homes(tree: ast.Module) -> list[str]:
    """The modules (relative names) of a ``lazy_exports(__name__, homes)`` call, homes a dict
    literal or the name of a module-level one, and of a module-level ``_LAZY`` dict (a
    package's own ``__getattr__``'s homes)."""
    dicts = {
        target.id: node.value
        for node in tree.body
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict)
        for target in node.targets
        if isinstance(target, ast.Name)
    }
    out = [value.value for value in dicts["_LAZY"].values] if "_LAZY" in dicts else []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_exports"):
            continue
        homes = node.args[1]
        if isinstance(homes, ast.Name):
            homes = dicts[homes.id]
        assert isinstance(homes, ast.Dict), ast.dump(node)
        out += [value.value for value in homes.values]
    return out


def _targets(name: str, path: Path) -> set[str]:
    """The package's modules that importing ``name`` (at ``path``) may import directly."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    found = set()

    def add(module: str) -> None:
        while module and module not in MODULES:  # a name inside a module: the module
            module = module.rpartition(".")[0]
        if module:
            found.add(module)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "slip_ros":
                    add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(base + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "slip_ros":
                continue
            for alias in node.names:
                full = f"{base}.{alias.name}"
                add(full if full in MODULES else base)
    for home in _lazy_homes(tree):
        add(f"{package}.{home}")
    # importing a.b.c runs the __init__ of a.b too, unless the importer is inside it
    inside = {package.rsplit(".", k)[0] for k in range(package.count(".") + 1)}
    for module in list(found):
        parts = module.split(".")
        found.update(
            ".".join(parts[:k]) for k in range(1, len(parts)) if ".".join(parts[:k]) not in inside
        )
    found.discard(name)
    return found


def _graph() -> dict[str, set[str]]:
    return {name: _targets(name, path) for name, path in MODULES.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as [a, b, ..., a], or None (iterative depth-first search)."""
    colour = dict.fromkeys(graph, 0)  # 0 new, 1 on the path, 2 done
    for root in sorted(graph):
        if colour[root]:
            continue
        path, todo = [root], [iter(sorted(graph[root]))]
        colour[root] = 1
        while todo:
            nxt = next(todo[-1], None)
            if nxt is None:
                colour[path.pop()] = 2
                todo.pop()
            elif colour[nxt] == 1:
                return path[path.index(nxt) :] + [nxt]
            elif colour[nxt] == 0:
                colour[nxt] = 1
                path.append(nxt)
                todo.append(iter(sorted(graph[nxt])))
    return None


def test_the_graph_sees_imports():
    """The graph holds the edges of each kind of import (so an empty graph cannot pass)."""
    graph = _graph()
    assert "slip_ros.model.robot" in graph["slip_ros.model.stride"]  # from .robot import
    assert "slip_ros.nodes.sim.node" in graph["slip_ros.nodes.sim"]  # lazy_exports
    assert "slip_ros.studies.figures.make" in graph["slip_ros.studies.figures"]  # _LAZY
    assert "slip_ros.model.terrain" in graph["slip_ros.model.simulate"]  # a package's name
    settings = graph["slip_ros.nodes.planner.settings"]  # from ...model.robot import
    assert {"slip_ros.model.robot", "slip_ros.model"} <= settings  # model/__init__ runs too
    assert "slip_ros.nodes" not in settings  # the importer is inside it


def test_cycle_search_finds_one():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_modules_short():
    long = {
        name: n
        for name, path in MODULES.items()
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines: {long}"


#: what the executables' and analyze's modules import: no scipy, numba or matplotlib (each
#: 0.3-0.8 s of CPU), which the functions needing them import (the sim's first stride,
#: the planner's kernel thread, analyze's stride map and plots)
LIGHT_ENTRY_POINTS = [
    ("slip_ros.nodes.sim.process", True),
    ("slip_ros.nodes.planner.process", True),
    ("slip_ros.nodes.planner.node", True),
    ("slip_ros.nodes.recorder.process", True),
    ("slip_ros.cli.analyze", False),
    ("slip_ros.model", False),
    ("slip_ros.model.hopper", False),
    ("slip_ros.model.batch", False),
    ("slip_ros.planning.table", False),
    ("slip_ros.analysis", False),
]
HEAVY = ("scipy", "numba", "matplotlib")


def _heavy_loaded(name: str) -> set[str]:
    """Which of HEAVY importing ``name`` loads, in a fresh interpreter."""
    code = f"import sys, {name}; print(sorted({{m.split('.')[0] for m in sys.modules}}))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    return set(ast.literal_eval(done.stdout.splitlines()[-1])) & set(HEAVY)


@pytest.mark.parametrize("name,ros", LIGHT_ENTRY_POINTS)
def test_entry_points_import_no_scipy_numba_or_matplotlib(name, ros):
    if ros and not ROS:
        pytest.skip(f"{name} needs ROS 2")
    assert not _heavy_loaded(name), f"importing {name} loads {sorted(_heavy_loaded(name))}"


@pytest.mark.parametrize(
    "module,preloaded",
    [("slip_ros.nodes.sim.process", True), ("slip_ros.nodes.recorder.process", False)],
)
def test_stride_integrating_executables_preload_scipy_integrate(module, preloaded):
    """The sim's entry imports scipy.integrate in a thread beside its modules; the others
    (here the recorder) never import it."""
    if not ROS:
        pytest.skip(f"{module} needs ROS 2")
    code = (
        "import sys, threading; from slip_ros.nodes.entry import quiet_import; "
        f"quiet_import({module!r}); from slip_ros.model import stride; "
        "[t.join(60) for t in stride._preloading]; "
        "print(len(stride._preloading), 'scipy.integrate' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[-2:] == ([str(int(preloaded)), str(preloaded)])


def test_heavy_import_check_sees_them():
    assert "numba" in _heavy_loaded("slip_ros.model.stance_jit")  # (numba loads scipy itself)
    assert _heavy_loaded("slip_ros.analysis.plot_style") == {"matplotlib"}


def _needs_ros(missing: str) -> bool:
    root = missing.split(".")[0]
    return root in ROS_ROOTS or root.endswith(("_msgs", "_interfaces"))


@pytest.mark.parametrize("name", sorted(n for n in MODULES if not n.endswith(".__main__")))
def test_module_imports(name):
    """Every module imports (a __main__ runs its process: left out)."""
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if not ROS and _needs_ros(exc.name or ""):
            pytest.skip(f"{name} needs ROS 2 ({exc.name} is missing)")
        raise
