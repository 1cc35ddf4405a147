"""The package's layers import only downward, and no layer folder imports itself in a circle.

Layers (docs/architecture.md), lowest first:

0. science, free of ROS: ``suture_planner.core`` and ``raven_bridge.robot`` (and the two
   package inits, which re-export science only);
1. ROS adapters: ``suture_planner.ros`` and ``raven_bridge.nodes``;
2. applications: ``suture_planner.apps``.

The imports are read from the source with :mod:`ast` (module-level and function-level alike),
so a lazy import inside a function counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("suture_planner", "raven_bridge")
LAYER_OF_FOLDER = {
    "suture_planner": 0,
    "raven_bridge": 0,
    "suture_planner.core": 0,
    "raven_bridge.robot": 0,
    "suture_planner.ros": 1,
    "raven_bridge.nodes": 1,
    "suture_planner.apps": 2,
}
ROS_MODULES = ("rclpy", "suture_msgs", "std_msgs", "sensor_msgs", "geometry_msgs",
               "trajectory_msgs", "visualization_msgs", "nav_msgs", "std_srvs",
               "builtin_interfaces", "action_msgs", "diagnostic_msgs", "rcl_interfaces")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _folder(module: str) -> str:
    """The layer folder a module belongs to: the longest key of LAYER_OF_FOLDER it is under."""
    best = ""
    for folder in LAYER_OF_FOLDER:
        if (module == folder or module.startswith(folder + ".")) and len(folder) > len(best):
            best = folder
    if not best:
        raise AssertionError(f"{module} lies in no layer folder")
    return best


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def _package_modules() -> dict[str, Path]:
    return {_module_name(path): path for package in PACKAGES
            for path in sorted((ROOT / package).rglob("*.py"))}


MODULES = _package_modules()


def _internal_targets(path: Path) -> set[str]:
    """Modules or packages of ours that ``path`` imports (``from a import b`` names a.b when
    a.b is a module, else a)."""
    targets = set()
    for name in _imports(path):
        if name.split(".")[0] not in PACKAGES:
            continue
        while name and name not in MODULES:
            name = name.rpartition(".")[0]
        if name:
            targets.add(name)
    return targets


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_downward(module: str) -> None:
    own_layer = LAYER_OF_FOLDER[_folder(module)]
    upward = sorted(target for target in _internal_targets(MODULES[module])
                    if LAYER_OF_FOLDER[_folder(target)] > own_layer)
    assert not upward, f"{module} (layer {own_layer}) imports from a layer above: {upward}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if LAYER_OF_FOLDER[_folder(m)] == 0))
def test_science_is_ros_free(module: str) -> None:
    ros = sorted(name for name in _imports(MODULES[module])
                 if name.split(".")[0] in ROS_MODULES)
    assert not ros, f"{module} is science (layer 0) but imports ROS: {ros}"


def test_layer_folders_have_no_cycle() -> None:
    edges: dict[str, set[str]] = {folder: set() for folder in LAYER_OF_FOLDER}
    for module, path in MODULES.items():
        source = _folder(module)
        for target in _internal_targets(path):
            # A package init is its folder's front door; importing it is not a dependency of
            # one folder on another's contents.
            if target in PACKAGES:
                continue
            if _folder(target) != source:
                edges[source].add(_folder(target))
    visiting: list[str] = []
    done: set[str] = set()

    def visit(folder: str) -> None:
        if folder in done:
            return
        assert folder not in visiting, f"circular imports: {' -> '.join([*visiting, folder])}"
        visiting.append(folder)
        for target in sorted(edges[folder]):
            visit(target)
        visiting.pop()
        done.add(folder)

    for folder in sorted(edges):
        visit(folder)


def test_the_walk_sees_the_packages() -> None:
    """The test would pass vacuously if it found no modules: make sure it reads the tree."""
    assert "suture_planner.core.model" in MODULES
    assert "raven_bridge.nodes.mock_raven_node" in MODULES
    conversions = _imports(MODULES["suture_planner.ros.conversions"])
    assert any(name.startswith("suture_msgs") for name in conversions)
