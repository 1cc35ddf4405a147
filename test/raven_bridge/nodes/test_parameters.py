"""The Raven nodes' YAML files and declared parameters agree: names, types and defaults."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from raven_bridge.nodes import ik_node, mock_raven_node

CONFIG = Path(__file__).resolve().parents[3] / "config"


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


@pytest.mark.parametrize("file, node, specs", [
    ("mock_raven.yaml", "mock_raven_node", mock_raven_node.PARAMETERS),
    ("raven_ik.yaml", "raven_ik_node", ik_node.PARAMETERS),
])
def test_yaml_holds_every_declared_parameter_at_its_default(file, node, specs) -> None:
    values = _flatten(yaml.safe_load((CONFIG / file).read_text())[node]["ros__parameters"])
    assert set(values) == set(specs)
    for name, spec in specs.items():
        assert type(values[name]) is type(spec.default), name
        assert values[name] == pytest.approx(spec.default), name
        descriptor = spec.descriptor(name)
        assert descriptor.description and descriptor.read_only == spec.read_only
        if isinstance(spec.default, float) and spec.low is not None:
            assert spec.low <= spec.default <= spec.high, name


def test_every_safety_parameter_is_live_and_bounded_above_zero() -> None:
    specs = mock_raven_node.PARAMETERS
    for name in ("servo_timeout", "servo_step_limit", "start_tolerance", "max_goal_points"):
        assert not specs[name].read_only, name
    assert specs["servo_timeout"].low > 0 and specs["max_goal_points"].low >= 1
    assert not ik_node.PARAMETERS["max_joint_step"].read_only
