"""The joint offsets of a trial: seeded by (seed, trial), per arm, scaled by their std, and the
same for the mock driver of that trial as for its replay without ROS."""

import numpy as np

from raven_bridge.robot.joint_errors import JOINT_OFFSET_STD, trial_joint_offsets
from suture_planner.apps.trials.run import TrialOptions


def test_offsets_are_seeded_per_trial_and_differ_between_arms_and_trials():
    first = trial_joint_offsets(4, 2)
    again = trial_joint_offsets(4, 2)
    other = trial_joint_offsets(4, 3)
    for arm in ("left", "right"):
        np.testing.assert_array_equal(first[arm], again[arm])
        assert not np.allclose(first[arm][:5], other[arm][:5])
    assert not np.allclose(first["left"][:5], first["right"][:5])


def test_offsets_follow_their_std_and_none_on_the_jaws():
    assert all(np.all(o == 0.0) for o in trial_joint_offsets(1, 0, (0.0,) * 7).values())
    draws = np.array([trial_joint_offsets(1, k)["right"] for k in range(400)])
    np.testing.assert_array_equal(draws[:, 5:], 0.0)
    np.testing.assert_allclose(draws[:, :5].std(axis=0), JOINT_OFFSET_STD[:5], rtol=0.15)


def test_the_mock_driver_of_a_trial_gets_these_offsets():
    options = TrialOptions(seed=7)
    for trial in range(3):
        parameters = options.driver_parameters(trial)
        for arm, offset in trial_joint_offsets(7, trial).items():
            np.testing.assert_array_equal(parameters[f"{arm}.joint_offset"], offset)
