"""What can go wrong between a plan and its stitch: the error model of the prediction (no ROS).

Three sources, each a zero-mean Gaussian with the standard deviations below:

* tissue measurement: the tissue angle, the entry-exit distance, the wound width, and the
  wound frame's pose in the suture plane (position along each plane axis, rotation about the
  needle axis);
* needle in the jaw: the grasp position along the needle (arc length, + toward the tip) and
  the needle's angle in the jaw (rotation in the needle's plane about the grasp point);
* robot: a constant offset per joint and the sensor noise per joint, the quantities the mock
  driver injects, with its defaults (:mod:`raven_bridge.robot.joint_errors`).

Units: mm and rad, except the joint arrays, which keep the robot's units (rad, insertion in m).
The defaults of the tissue and grasp parts are this package's assumptions (docs/uncertainty.md),
not measured figures. ``config/error_model.yaml`` documents the same defaults.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from raven_bridge.robot.joint_errors import JOINT_NOISE_STD, JOINT_OFFSET_STD
from suture_planner.core.data_files import read_data_file
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.validation import non_negative

JOINT_COUNT = len(JOINT_OFFSET_STD)


@dataclass(frozen=True)
class ErrorModel:
    """Standard deviations of every error source (mm, rad; joints in rad and m); all >= 0."""

    tissue_angle_std: float = math.radians(2.0)
    entry_exit_distance_std: float = 0.3
    wound_width_std: float = 0.2
    wound_position_std: float = 0.3
    wound_rotation_std: float = math.radians(1.0)
    grasp_position_std: float = 0.5
    grasp_angle_std: float = math.radians(2.0)
    joint_offset_std: tuple[float, ...] = JOINT_OFFSET_STD
    joint_noise_std: tuple[float, ...] = JOINT_NOISE_STD

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name.startswith("joint_"):
                object.__setattr__(self, item.name, _joint_stds(item.name, value))
            else:
                object.__setattr__(self, item.name, _std(item.name, value))

    @classmethod
    def zero(cls) -> ErrorModel:
        """No error at all: a prediction then equals the nominal plan."""
        return cls(**{item.name: (0.0,) * JOINT_COUNT if item.name.startswith("joint_") else 0.0
                      for item in fields(cls)})

    def scaled(self, factor: float) -> ErrorModel:
        """Every standard deviation multiplied by ``factor`` (>= 0)."""
        factor = _std("factor", factor)
        changes = {}
        for item in fields(self):
            value = getattr(self, item.name)
            changes[item.name] = (tuple(factor * v for v in value) if isinstance(value, tuple)
                                  else factor * value)
        return replace(self, **changes)

    @property
    def is_zero(self) -> bool:
        return self == ErrorModel.zero()

    def as_dict(self) -> dict[str, Any]:
        return {item.name: (list(v) if isinstance(v := getattr(self, item.name), tuple) else v)
                for item in fields(self)}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ErrorModel:
        """An error model from a mapping of field names (missing ones keep their default)."""
        if not isinstance(values, Mapping):
            raise InvalidInputError("error_model", f"must be a mapping, got {values!r}")
        known = {item.name for item in fields(cls)}
        unknown = sorted(str(k) for k in values if k not in known)
        if unknown:
            raise InvalidInputError("error_model", f"unknown field(s) {unknown}; known: "
                                                   f"{sorted(known)}")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items()})

    @classmethod
    def load(cls, path: str | Path) -> ErrorModel:
        """Read a YAML file like ``config/error_model.yaml`` (top-level key ``error_model``)."""
        data = read_data_file(path, "error_model")
        if isinstance(data, dict) and set(data) == {"error_model"}:
            data = data["error_model"]
        return cls.from_mapping(data or {})


def _std(name: str, value: object) -> float:
    """A standard deviation: a finite number >= 0, else an error naming the field."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InvalidInputError(name, f"must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise InvalidInputError(name, f"must be finite, got {number!r}")
    if number < 0.0:
        raise InvalidInputError(name, f"a standard deviation must be >= 0, got {number!r}")
    return number


def _joint_stds(name: str, values: object) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise InvalidInputError(name, f"must be {JOINT_COUNT} numbers, got {values!r}")
    if len(values) != JOINT_COUNT:
        raise InvalidInputError(name, f"must hold {JOINT_COUNT} values (shoulder, elbow, ins, "
                                      f"roll, wrist, jaw1, jaw2), got {len(values)}")
    return tuple(_std(f"{name}[{i}]", v) for i, v in enumerate(values))


@dataclass(frozen=True)
class TissueUncertainty:
    """Std of a wound's estimate (e.g. fitted to a point cloud): tissue angle (rad), wound
    width (mm) and the wound line's rms residual (mm, taken as the std of the wound frame's
    position in the suture plane). They replace the error model's tissue terms."""

    tissue_angle_std: float
    wound_width_std: float
    line_rms_mm: float

    def __post_init__(self) -> None:
        for name in ("tissue_angle_std", "wound_width_std", "line_rms_mm"):
            object.__setattr__(self, name, non_negative(name, getattr(self, name)))

    def applied_to(self, model: ErrorModel) -> ErrorModel:
        """``model`` with its tissue terms taken from this estimate."""
        return replace(model, tissue_angle_std=self.tissue_angle_std,
                       wound_width_std=self.wound_width_std,
                       wound_position_std=self.line_rms_mm)
