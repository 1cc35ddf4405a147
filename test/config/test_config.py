"""config/plan_request.yaml, the request the README sends with `ros2 service call` (every key
is a field of suture_msgs/srv/PlanSuture, with a value of its type, and it plans), and
config/suture.rviz (the plan, latched, in raven_base)."""

from __future__ import annotations

from pathlib import Path

import yaml
from builtin_interfaces.msg import Time
from suture_msgs.srv import PlanSuture

from suture_planner.core.paper import PAPER_NEEDLE
from suture_planner.ros.planner_service import (
    PARAMETER_DEFAULTS,
    answer_plan_request,
    settings_from_parameters,
)

REQUEST_FILE = Path(__file__).resolve().parents[2] / "config" / "plan_request.yaml"


def _fill(message, values: dict, path: str = "") -> None:
    """Set ``values`` on ``message`` as `ros2 service call` does, refusing unknown fields and
    values of another type (no silent conversion hides a typo)."""
    fields = message.get_fields_and_field_types()
    for key, value in values.items():
        assert key in fields, f"{path}{key} is no field of {type(message).__name__}"
        current = getattr(message, key)
        if isinstance(value, dict):
            _fill(current, value, f"{path}{key}.")
        elif isinstance(current, float):
            assert isinstance(value, float), f"{path}{key}: write {value!r} as a float"
            setattr(message, key, value)
        else:
            setattr(message, key, value)


def test_the_ready_request_is_a_valid_plan_suture_request_that_plans_the_paper_case():
    request = PlanSuture.Request()
    _fill(request, yaml.safe_load(REQUEST_FILE.read_text()))
    assert request.tissue.wound_frame.header.frame_id == "raven_base"
    response, outcome = answer_plan_request(
        request, settings_from_parameters(PARAMETER_DEFAULTS), Time())
    assert response.success, response.message
    assert response.needle.name == PAPER_NEEDLE and outcome is not None


def test_the_rviz_config_shows_the_plan_in_raven_base():
    from suture_planner.ros import contract

    config = yaml.safe_load((REQUEST_FILE.parent / "suture.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == contract.ROBOT_FRAME
    topics = {d["Class"]: d.get("Topic", {}) for d in manager["Displays"]}
    for kind, topic in (("Path", contract.TIP_PATH_TOPIC),
                        ("MarkerArray", contract.PLAN_MARKERS_TOPIC)):
        shown = topics[f"rviz_default_plugins/{kind}"]
        assert shown["Value"] == topic
        assert shown["Durability Policy"] == "Transient Local"  # the plan is latched
