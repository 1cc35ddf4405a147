"""Where the stitch sits in the Raven II work cell: the default wound frame (no ROS).

The wound frame's pose in ``raven_base`` (m) used by the trials and the console unless told
otherwise. It was chosen so that both arms reach the paper's whole stitch with either arm
driving: the needle's rotation axis (wound y) points forward and down at 65 degrees from the
vertical, along the instruments, the tissue faces up and forward (wound z 25 degrees from the
vertical), the entry side points to the right arm (-y), 5 cm forward of and 13 cm below the
remote centres of motion. ``test/raven_bridge/test_ik_node.py`` checks that it stays reachable.
"""

from __future__ import annotations

import numpy as np

ROBOT_FRAME = "raven_base"
WOUND_POSITION_M = (0.05, 0.0, -0.13)
WOUND_TILT_RAD = np.radians(65.0)


def default_wound_pose() -> np.ndarray:
    """The default wound frame in raven_base as a 4x4 transform (m)."""
    y_axis = np.array([np.sin(WOUND_TILT_RAD), 0.0, -np.cos(WOUND_TILT_RAD)])
    z_axis = np.array([np.cos(WOUND_TILT_RAD), 0.0, np.sin(WOUND_TILT_RAD)])
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack((np.cross(y_axis, z_axis), y_axis, z_axis))
    pose[:3, 3] = WOUND_POSITION_M
    return pose
