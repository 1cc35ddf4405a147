"""Raven II software joints of one arm: names, limits, home, speed limits, jaw <-> grasp mapping.

Joint order and CRTK names: docs/raven2.md §1 (S1 ``defines.h``). Position limits: software
limits of §6 (RAVEN grasper, identical for both arms). Home: §7. Jaw <-> grasp-yaw mapping: §8.
Velocity / acceleration limits are *not* given per joint by S1; the values below are
conservative choices bounded by S1 ``defines.h`` ``V_MAX`` = 3 rad/s and ``A_MAX`` = 1 rad/s².
Units: rad, insertion in m.
"""

from __future__ import annotations

import numpy as np

ARMS = ("left", "right")
"""Arm names: left = gold (DH table 0), right = green (DH table 1) (docs/raven2.md §1)."""

JOINTS = ("shoulder", "elbow", "ins", "roll", "wrist", "jaw1", "jaw2")
"""The 7 software joints of one arm, in S1 order (insertion in m, others rad)."""

_DEG = np.pi / 180.0


def _frozen(values: list[float]) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


LOWER = _frozen([0.0, 45 * _DEG, 0.23, -182 * _DEG, -70 * _DEG, -105 * _DEG, -105 * _DEG])
UPPER = _frozen([90 * _DEG, 135 * _DEG, 0.56, 182 * _DEG, 70 * _DEG, 105 * _DEG, 105 * _DEG])

HOME = _frozen([30 * _DEG, 90 * _DEG, 0.40, 0.0, 0.0, 45 * _DEG, 45 * _DEG])
"""Joint targets after homing (S1 defines.h / tools.cpp): yaw 0, opening 90°."""

VELOCITY_LIMIT = _frozen([1.0, 1.0, 0.05, 3.0, 3.0, 3.0, 3.0])
"""Conservative joint speed limits [rad/s, m/s]: arm joints 1 rad/s, insertion 5 cm/s,
tool joints V_MAX = 3 rad/s (S1 defines.h). Choices, not measured hardware limits."""

ACCELERATION_LIMIT = _frozen([1.0, 1.0, 0.1, 1.0, 1.0, 1.0, 1.0])
"""Conservative joint acceleration limits [rad/s², m/s²]: A_MAX = 1 rad/s² (S1 defines.h) for
the revolute joints, 0.1 m/s² for insertion (a choice)."""

JAW_LIMIT = 105 * _DEG
"""|jaw1|, |jaw2| software limit of the RAVEN grasper (§6)."""


def check_arm(arm: str) -> str:
    """Return ``arm`` if it is "left" or "right", else raise ValueError."""
    if arm not in ARMS:
        raise ValueError(f"arm must be one of {ARMS}, got {arm!r}")
    return arm


def joint_names(arm: str) -> tuple[str, ...]:
    """CRTK joint names of one arm, e.g. ``left_shoulder … left_jaw2`` (docs/raven2.md §1)."""
    return tuple(f"{check_arm(arm)}_{j}" for j in JOINTS)


def grasp_yaw(jaw1: float, jaw2: float) -> float:
    """Grasp yaw θ6 = (jaw2 − jaw1)/2: angle of the jaw bisector x6 (§8)."""
    return 0.5 * (jaw2 - jaw1)


def grasp_opening(jaw1: float, jaw2: float) -> float:
    """Grasp opening G = jaw1 + jaw2 (§8)."""
    return jaw1 + jaw2


def jaws(yaw: float, opening: float) -> tuple[float, float]:
    """Jaw angles for a grasp yaw and opening: jaw1 = −yaw + G/2, jaw2 = yaw + G/2 (§8)."""
    return -yaw + 0.5 * opening, yaw + 0.5 * opening


def grasp_joint_name(arm: str) -> str:
    """The grasp device's one joint, the opening G, e.g. ``left_grasp`` (docs/crtk.md)."""
    return f"{check_arm(arm)}_grasp"


def with_grasp_opening(q: np.ndarray, opening: float) -> np.ndarray:
    """The arm joints ``q`` with the jaws set to ``opening`` at ``q``'s grasp yaw."""
    jaw1, jaw2 = JOINTS.index("jaw1"), JOINTS.index("jaw2")
    changed = np.array(q, dtype=float)
    changed[jaw1], changed[jaw2] = jaws(grasp_yaw(q[jaw1], q[jaw2]), opening)
    return changed


def yaw_limit(opening: float) -> float:
    """Largest |yaw| keeping both jaws within ±105° at this opening: 105° − |G|/2.

    Negative when the opening itself is infeasible (|G| > 210°).
    """
    return JAW_LIMIT - 0.5 * abs(opening)
