"""Error model: defaults from one source, validation naming the field, YAML, scaling."""

import math
from dataclasses import fields
from pathlib import Path

import pytest

from raven_bridge.robot.joint_errors import JOINT_NOISE_STD, JOINT_OFFSET_STD
from suture_planner.core.error_model import ErrorModel
from suture_planner.core.errors import InvalidInputError

ROOT = Path(__file__).resolve().parents[3]
SCALARS = [f.name for f in fields(ErrorModel) if not f.name.startswith("joint_")]


def test_robot_part_defaults_are_what_the_mock_driver_injects() -> None:
    from raven_bridge.nodes.mock_raven_node import PARAMETER_DEFAULTS
    from suture_planner.apps.trials.run import TrialOptions

    model = ErrorModel()
    assert model.joint_noise_std == JOINT_NOISE_STD == tuple(PARAMETER_DEFAULTS["noise_std"])
    assert model.joint_offset_std == JOINT_OFFSET_STD == TrialOptions().joint_offset_std


def test_the_yaml_config_holds_the_defaults() -> None:
    assert ErrorModel.load(ROOT / "config" / "error_model.yaml") == ErrorModel()


@pytest.mark.parametrize("name", SCALARS)
@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, "1", True])
def test_a_bad_std_is_refused_naming_the_field(name: str, bad: object) -> None:
    with pytest.raises(InvalidInputError) as error:
        ErrorModel(**{name: bad})
    assert error.value.field == name


@pytest.mark.parametrize("name", ["joint_offset_std", "joint_noise_std"])
def test_a_bad_joint_std_is_refused_naming_the_joint(name: str) -> None:
    with pytest.raises(InvalidInputError) as error:
        ErrorModel(**{name: (0.0, 0.0, -1e-3, 0.0, 0.0, 0.0, 0.0)})
    assert error.value.field == f"{name}[2]"
    with pytest.raises(InvalidInputError, match="7 values") as error:
        ErrorModel(**{name: (0.0,) * 6})
    assert error.value.field == name


def test_unknown_fields_and_missing_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="tissue_angle_sd"):
        ErrorModel.from_mapping({"tissue_angle_sd": 0.1})
    with pytest.raises(InvalidInputError, match="not found"):
        ErrorModel.load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("error_model:\n  grasp_angle_std: -1\n")
    with pytest.raises(InvalidInputError) as error:
        ErrorModel.load(bad)
    assert error.value.field == "grasp_angle_std"


def test_scaling_and_zero() -> None:
    doubled = ErrorModel().scaled(2.0)
    assert doubled.grasp_position_std == 2.0 * ErrorModel().grasp_position_std
    assert doubled.joint_offset_std == tuple(2.0 * v for v in JOINT_OFFSET_STD)
    assert ErrorModel().scaled(0.0) == ErrorModel.zero()
    assert ErrorModel.zero().is_zero and not ErrorModel().is_zero
    assert ErrorModel.from_mapping(ErrorModel().as_dict()) == ErrorModel()
