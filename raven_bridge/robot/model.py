"""Locate and load the Raven II URDF (urdf/raven_ii.urdf) into Pinocchio.

The URDF holds both arms under ``raven_base``; each arm's chain starts at its own base frame
(DH frame 0 at the RCM, docs/raven2.md §7). The base placement of each arm is a site parameter (§9):
:func:`urdf_xml` rewrites it for robot_state_publisher, :func:`load_arm_model` reduces the robot
to one arm's 6-DOF kinematic chain (shoulder … wrist + grasp yaw) expressed in that arm's base.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from raven_bridge.robot.joints import check_arm

PACKAGE = "suture_planner"
URDF_NAME = "raven_ii.urdf"

CHAIN_JOINTS = ("shoulder", "elbow", "ins", "roll", "wrist", "grasp_yaw_b")
"""Per-arm URDF joints kept in the IK chain. ``grasp_yaw_b`` carries the whole grasp yaw when
``grasp_yaw_a`` is locked at 0 (the two mimic halves of the URDF, §8)."""


def urdf_path() -> Path:
    """Path of raven_ii.urdf: the installed share dir if ament_index finds the package,
    else the source tree's ``urdf/`` at the repository root."""
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory(PACKAGE)) / "urdf" / URDF_NAME
        if installed.is_file():
            return installed
    except (ImportError, LookupError, OSError):  # no ament, unknown package, no AMENT_PREFIX_PATH
        pass
    return Path(__file__).resolve().parents[2] / "urdf" / URDF_NAME  # from raven_bridge/robot/


def _origin_attributes(transform: np.ndarray) -> dict[str, str]:
    """URDF ``origin`` xyz/rpy attributes of a 4x4 transform (rpy: fixed X, Y, Z axes)."""
    rpy = pin.rpy.matrixToRpy(transform[:3, :3])
    return {
        "xyz": " ".join(f"{v:.17g}" for v in transform[:3, 3]),
        "rpy": " ".join(f"{v:.17g}" for v in rpy),
    }


def urdf_xml(base_transforms: Mapping[str, np.ndarray] | None = None) -> str:
    """URDF text, with ``{arm: T}`` replacing the raven_base → arm base placements (4x4, m)."""
    root = ET.parse(urdf_path()).getroot()
    for arm, transform in (base_transforms or {}).items():
        joint = root.find(f"joint[@name='{check_arm(arm)}_base_joint']")
        if joint is None:
            raise ValueError(f"{urdf_path()} has no joint {arm}_base_joint")
        joint.find("origin").attrib.update(_origin_attributes(as_transform(transform)))
    return ET.tostring(root, encoding="unicode")


def as_transform(transform: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Validate a rigid 4x4 transform, or a stack (..., 4, 4) of them; raise ValueError if not."""
    transform = np.asarray(transform, dtype=float)
    if transform.shape[-2:] != (4, 4):
        raise ValueError(f"expected 4x4 transforms, got shape {transform.shape}")
    rotation = transform[..., :3, :3]
    gram = np.swapaxes(rotation, -1, -2) @ rotation - _IDENTITY
    if not (
        np.abs(gram).max() <= tol  # also False for NaN
        and np.abs(transform[..., 3, :] - _LAST_ROW).max() <= tol
        and np.min(np.linalg.det(rotation)) > 0.0
    ):
        raise ValueError("not a rigid transform (rotation not orthonormal, or bad last row)")
    return transform


_IDENTITY = np.eye(3)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


@lru_cache(maxsize=1)
def _robot_model() -> pin.Model:
    return pin.buildModelFromXML(urdf_xml())


def load_robot_model(base_transforms: Mapping[str, np.ndarray] | None = None) -> pin.Model:
    """Both arms as one Pinocchio model rooted at raven_base (mimic joints left independent)."""
    if not base_transforms:
        return pin.Model(_robot_model())
    return pin.buildModelFromXML(urdf_xml(base_transforms))


@dataclass(frozen=True)
class ArmModel:
    """One arm's 6-DOF chain (q = shoulder, elbow, ins, roll, wrist, yaw) in its base frame."""

    arm: str
    model: pin.Model
    tool_frame: int
    grasp_frame: int
    base_transform: np.ndarray
    """Pose of the arm base (DH frame 0, RCM) in raven_base, 4x4."""
    tool_to_grasp: np.ndarray
    """Pose of the needle-grasp frame in the tool frame, 4x4."""


def load_arm_model(arm: str, base_transform: np.ndarray | None = None) -> ArmModel:
    """Reduce the robot to one arm's chain, re-rooted so Pinocchio's world is the arm base.

    ``base_transform`` (4x4, raven_base → arm base) overrides the URDF default; it only changes
    :attr:`ArmModel.base_transform`, since the chain itself is expressed in the arm base.
    """
    check_arm(arm)
    full = _robot_model()
    keep = {f"{arm}_{name}" for name in CHAIN_JOINTS}
    locked = [i for i in range(1, full.njoints) if full.names[i] not in keep]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    if tuple(model.names[1:]) != tuple(f"{arm}_{name}" for name in CHAIN_JOINTS):
        raise RuntimeError(f"unexpected chain in {urdf_path()}: {list(model.names[1:])}")

    base = pin.SE3(model.frames[model.getFrameId(f"{arm}_base")].placement)
    model.jointPlacements[1] = base.actInv(model.jointPlacements[1])
    for frame in model.frames:
        if frame.parentJoint == 0:
            frame.placement = base.actInv(frame.placement)

    tool = model.getFrameId(f"{arm}_tool")
    grasp = model.getFrameId(f"{arm}_needle_grasp")
    tool_to_grasp = model.frames[tool].placement.actInv(model.frames[grasp].placement)
    default = base.homogeneous
    return ArmModel(
        arm=arm,
        model=model,
        tool_frame=tool,
        grasp_frame=grasp,
        base_transform=default if base_transform is None else as_transform(base_transform).copy(),
        tool_to_grasp=tool_to_grasp.homogeneous,
    )
