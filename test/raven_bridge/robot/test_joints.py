"""The jaw <-> grasp mapping the grasp device relies on (docs/raven2.md §8)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from raven_bridge.robot.joints import (
    HOME,
    grasp_joint_name,
    grasp_opening,
    grasp_yaw,
    with_grasp_opening,
)

ANGLE = st.floats(-1.5, 1.5)


@given(ANGLE, ANGLE, ANGLE)
def test_a_new_opening_keeps_the_yaw_and_every_other_joint(jaw1, jaw2, opening):
    q = np.array(HOME, dtype=float)
    q[5], q[6] = jaw1, jaw2
    changed = with_grasp_opening(q, opening)
    assert np.isclose(grasp_opening(changed[5], changed[6]), opening)
    assert np.isclose(grasp_yaw(changed[5], changed[6]), grasp_yaw(jaw1, jaw2))
    np.testing.assert_array_equal(changed[:5], q[:5])
    assert q[5] == jaw1  # the input is left as it was


def test_the_grasp_joint_is_named_after_its_arm():
    assert grasp_joint_name("left") == "left_grasp"
