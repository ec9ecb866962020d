"""The package's layers: each subpackage imports only the layers below it.

model/ (physics) -> planning/ -> studies/ -> analysis/ -> nodes/ -> cli/ (every verb, on
top); bag/ sits beside model/ and reads or writes files only.  studies/ and analysis/ are
siblings with one direction: analysis/ may draw a study's figure (the Fig. 7 map under a
bag's strides), studies/ read no bag and import no analysis/.  Every import in every
module counts, those inside functions too.  ``slip_ros`` (the package's ``__version__``),
``slip_ros.topics``, ``slip_ros.resources`` and ``slip_ros.lazy`` are leaves every layer
may use.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "slip_ros"
LEAVES = {"slip_ros", "slip_ros.topics", "slip_ros.resources", "slip_ros.lazy"}
#: subpackage -> the subpackages it may import (besides itself and the leaves)
ALLOWED = {
    "model": set(),
    "bag": set(),
    "planning": {"model"},
    "studies": {"model", "planning"},
    "analysis": {"model", "planning", "bag", "studies"},
    "nodes": {"model", "planning", "studies", "analysis", "bag"},
    "cli": {"model", "planning", "studies", "analysis", "bag", "nodes"},
}
#: subpackages that must run without ROS
NO_ROS = {"model", "bag", "planning", "studies", "analysis"}
ROS_MODULES = {
    "rclpy",
    "rosidl_runtime_py",
    "launch",
    "launch_ros",
    "ament_index_python",
    "std_msgs",
    "std_srvs",
    "nav_msgs",
    "geometry_msgs",
    "sensor_msgs",
    "diagnostic_msgs",
    "visualization_msgs",
    "rosgraph_msgs",
    "builtin_interfaces",
    "rcl_interfaces",
    "trajectory_msgs",
}
#: the ROS imports a no-ROS layer makes on purpose (lazily, one module each)
ROS_EXCEPTIONS = {
    # the message definitions a bag's schemas hold, looked up in the ament index (pure
    # Python) only when a type is not shipped with the package
    "slip_ros.bag.definitions": {"ament_index_python"},
    # --decoder rclpy: the bag's messages through rclpy's deserializer, on request
    "slip_ros.analysis.decode": {"rclpy"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved)."""
    return _imports_of(path.read_text(), _module_name(path), path.name == "__init__.py")


def _imports_of(source: str, name: str, is_package: bool) -> set[str]:
    package = name if is_package else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.add(target)
            out.update(f"{target}.{alias.name}" for alias in node.names)
    return out


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "slip_ros" or module in LEAVES or len(parts) < 2:
        return None
    return parts[1]


MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_imports_follow_the_layers(path):
    own = _layer(_module_name(path))
    if own is None:
        return  # the leaves
    assert own in ALLOWED, f"{_module_name(path)}: {own}/ is in no layer of ALLOWED"
    bad = []
    for target in sorted(_imports(path)):
        layer = _layer(target)
        if (
            target.startswith("slip_ros.")
            and target not in LEAVES
            and layer != own
            and layer not in ALLOWED[own]
            and _is_module(target)
        ):
            bad.append(target)
        top = target.split(".")[0]
        if (
            own in NO_ROS
            and top in ROS_MODULES
            and top not in ROS_EXCEPTIONS.get(_module_name(path), ())
        ):
            bad.append(f"{target} (ROS)")
    assert not bad, f"{_module_name(path)} ({own}/) imports {', '.join(bad)}"


def _is_module(name: str) -> bool:
    """True if ``name`` is a module or package of slip_ros (not a name inside one)."""
    rel = Path(*name.split(".")[1:])
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel).is_dir()


def test_the_check_sees_a_violation():
    """A lazy import inside a function, relative or absolute, is seen and resolved."""
    code = "def f():\n    from ..nodes import common\n    import rclpy\n"
    names = _imports_of(code, "slip_ros.model.probe", False)
    assert "slip_ros.nodes.common" in names and "rclpy" in names
    assert _layer("slip_ros.nodes.common") not in ALLOWED["model"]
    assert _is_module("slip_ros.nodes.common") and not _is_module("slip_ros.nodes.nothing")
