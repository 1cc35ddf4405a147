"""quaternion_xyzw agrees with scipy on any rotation, the half-turns included."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from raven_bridge.robot.quaternion import quaternion_xyzw

unit_vectors = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3)


def _same_rotation(q, expected) -> None:
    assert abs(abs(np.dot(q, expected)) - 1.0) < 1e-12
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    assert q[3] >= 0.0


@given(unit_vectors)
def test_any_rotation(vector) -> None:
    rotation = Rotation.from_quat(vector)
    _same_rotation(quaternion_xyzw(rotation.as_matrix()), rotation.as_quat())


def test_half_turns_and_identity() -> None:
    for axis in ("x", "y", "z"):
        rotation = Rotation.from_euler(axis, np.pi)
        _same_rotation(quaternion_xyzw(rotation.as_matrix()), rotation.as_quat())
    assert quaternion_xyzw(np.eye(3)) == (0.0, 0.0, 0.0, 1.0)
