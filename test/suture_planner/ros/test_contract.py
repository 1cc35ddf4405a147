"""The contract against config/*.yaml and against the parameters the running nodes declare:
names, types and defaults cannot drift apart."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from suture_planner.ros import contract

CONFIG = Path(__file__).resolve().parents[3] / "config"


def _flatten(tree: dict, prefix: str = "") -> dict:
    """Nested YAML keys as ROS parameter names (``left: {joint_offset: ...}`` ->
    ``left.joint_offset``)."""
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def _same_value(a, b) -> bool:
    """Equal value and type; a YAML float written as 0.0174... matches math.radians(1)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b, strict=True))
    if type(a) is not type(b):
        return False
    return math.isclose(a, b, rel_tol=1e-12) if isinstance(a, float) else a == b


@pytest.mark.parametrize("node", sorted(contract.NODE_PARAMETERS))
def test_the_parameter_file_holds_exactly_the_contract_defaults(node):
    document = yaml.safe_load((CONFIG / contract.PARAMETER_FILES[node]).read_text())
    assert list(document) == [node]
    in_file = _flatten(document[node]["ros__parameters"])
    specs = contract.NODE_PARAMETERS[node]
    assert set(in_file) == set(specs), (set(in_file) ^ set(specs))
    wrong = {name: (in_file[name], spec.default) for name, spec in specs.items()
             if not _same_value(in_file[name], spec.default)}
    assert not wrong, f"config/{contract.PARAMETER_FILES[node]} differs from the contract: {wrong}"


def test_every_parameter_says_what_it_is_and_numbers_say_their_unit():
    for node, specs in contract.NODE_PARAMETERS.items():
        for name, spec in specs.items():
            assert len(spec.description) > 15, (node, name)
            if isinstance(spec.default, float):
                assert "[" in spec.description, f"{node} {name}: no unit in its description"
            if spec.range is not None:
                low, high = spec.range
                assert low <= spec.default <= high, (node, name)


def _declared(ros, node_name: str) -> dict:
    """The parameters ``node_name`` declares, with their values (as Python values)."""
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python

    lister = ros.node.create_client(ListParameters, f"/{node_name}/list_parameters")
    getter = ros.node.create_client(GetParameters, f"/{node_name}/get_parameters")
    assert lister.wait_for_service(timeout_sec=60.0) and getter.wait_for_service(timeout_sec=10)
    names = [n for n in ros.call(lister, ListParameters.Request()).result.names
             if n not in ("use_sim_time", "start_type_description_service")]
    values = ros.call(getter, GetParameters.Request(names=names)).values
    return {name: _python(parameter_value_to_python(v)) for name, v in zip(names, values,
                                                                             strict=True)}


def _python(value):
    return [_python(v) for v in value] if hasattr(value, "__len__") and not isinstance(
        value, str) else value


@pytest.mark.parametrize("node", ["planner_node", "raven_ik_node", "mock_raven_node"])
def test_each_running_node_declares_the_contract_parameters(start_process, ros, node):
    process = start_process(node)
    declared = _declared(ros, node)
    specs = contract.NODE_PARAMETERS[node]
    assert set(declared) == set(specs), (set(declared) ^ set(specs), process.output())
    wrong = {name: (declared[name], spec.default) for name, spec in specs.items()
             if not _same_value(declared[name], spec.default)}
    assert not wrong, wrong


def test_the_recorder_reports_its_settings_as_read_only_described_parameters(start_process, ros,
                                                                              tmp_path):
    from rcl_interfaces.srv import DescribeParameters

    recorder = start_process("suture_recorder", "-o", str(tmp_path / "bag"),
                             "--discovery-period", "0.25", "/joint_states")
    declared = _declared(ros, "suture_recorder")
    assert declared == {"discovery_period": 0.25, "flush_interval": 1.0}, recorder.output()
    describe = ros.node.create_client(DescribeParameters, "/suture_recorder/describe_parameters")
    assert describe.wait_for_service(timeout_sec=10.0)
    descriptors = ros.call(describe, DescribeParameters.Request(names=list(declared))).descriptors
    assert all(d.read_only and "[s]" in d.description for d in descriptors)
