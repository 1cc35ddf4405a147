"""/plan_wound answers how sure it is: the wound's and every stitch's prediction, robust too.

One planner_node (the installed executable, its own OS process) serves the whole module.
"""

from __future__ import annotations

import math

import pytest
from suture_msgs.srv import PlanWound

from suture_planner.core.model import CONSTRAINT_NAMES
from test.suture_planner.ros.test_wound_service import wound_request as straight_wound_request


def wound_request(**changes) -> PlanWound.Request:
    """The straight wound of test_wound_service.py, with these request fields changed."""
    request = straight_wound_request()
    for name, value in changes.items():
        setattr(request, name, value)
    return request


@pytest.fixture(scope="module")
def planner(start_module_process, module_ros):
    """One planner_node for the module; calling it asks /plan_wound (None if no answer)."""
    node = start_module_process("planner_node")
    client = module_ros.node.create_client(PlanWound, "/plan_wound")
    assert client.wait_for_service(timeout_sec=30.0), node.output()
    return lambda request, timeout: module_ros.call(client, request, timeout)


def test_the_answer_carries_the_wounds_and_every_stitchs_prediction_in_si(planner):
    response = planner(wound_request(), timeout=60.0)
    assert response.success, response.message
    assert 0.0 < response.success_probability < 1.0
    assert len(response.spacing_std) == 3
    assert all(0.0 < v < 0.002 for v in response.spacing_std)  # metres, not mm
    assert not response.robust_reached
    for stitch in response.stitches:
        assert 0.0 < stitch.success_probability < 1.0
        assert list(stitch.constraint_names) == list(CONSTRAINT_NAMES)
        assert len(stitch.constraint_probabilities) == len(CONSTRAINT_NAMES)
        assert 0.0 < stitch.predicted_std.entry_error < 0.005  # metres
        assert 0.0 < stitch.predicted_std.entry_angle < 0.2  # rad
    # The stitches share the tissue measurement: the wound is not their product.
    product = math.prod(s.success_probability for s in response.stitches)
    assert response.success_probability > product


def test_a_robust_request_reaches_the_asked_probability_at_every_stitch(planner):
    nominal = planner(wound_request(), timeout=60.0)
    robust = planner(wound_request(robust=True, min_success=0.9), timeout=120.0)
    assert robust.success and robust.robust_reached, robust.message
    assert all(s.success_probability >= 0.9 for s in robust.stitches)
    assert [s.center.z for s in robust.stitches] != [s.center.z for s in nominal.stitches]
    whole = planner(wound_request(robust=True, min_success=0.9, whole_wound=True),
                    timeout=120.0)
    assert whole.robust_reached and whole.success_probability >= 0.9, whole.message


@pytest.mark.parametrize(("changes", "named"), [
    (dict(robust=True, min_success=1.0), "min_success"),
    (dict(robust=True, min_success=-0.5), "min_success"),
    (dict(min_success=0.9), "robust"),
    (dict(whole_wound=True), "robust"),
    (dict(robust=True, mode=PlanWound.Request.MODE_CONTINUOUS), "catalogue"),
])
def test_a_request_it_cannot_honour_is_refused_naming_the_field(planner, changes, named):
    response = planner(wound_request(**changes), timeout=60.0)
    assert not response.success
    assert named in response.message
