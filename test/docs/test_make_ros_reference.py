"""docs/ros2_reference.md says what the contract says.

Regenerate it with `python -m docs.make_ros_reference`.
"""

from docs.make_ros_reference import OUTPUT, render
from suture_planner.ros import contract


def test_the_reference_page_is_up_to_date_with_the_contract():
    assert OUTPUT.read_text() == render(), "run: python -m docs.make_ros_reference"


def test_it_names_every_parameter_and_launch_argument():
    page = render()
    for parameters in contract.NODE_PARAMETERS.values():
        for name in parameters:
            assert f"`{name}`" in page
    for name in contract.LAUNCH_ARGUMENTS:
        assert f"`{name}`" in page
