"""The joint errors the mock Raven II injects: the one source of their standard deviations.

Per joint, in arm joint order ``shoulder, elbow, ins, roll, wrist, jaw1, jaw2`` (rad; insertion
in m). The mock driver's sensor noise (``mock_raven_node`` parameter ``noise_std``), the constant
joint offsets the trials draw per arm and trial (``suture_trials``), and the robot part of the
planner's error model (:mod:`suture_planner.core.error_model`) all read these numbers, so the
model predicts the errors the mock robot makes. They are choices of this package, not measured
Raven II figures: a constant offset of 3 mrad on the cable-driven arm joints (0.3 mm on the
insertion) and 0.2 mrad of encoder noise (0.02 mm), none on the jaws' offsets.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from raven_bridge.robot.joints import ARMS

JOINT_NOISE_STD: tuple[float, ...] = (2e-4, 2e-4, 2e-5, 2e-4, 2e-4, 2e-4, 2e-4)
"""Standard deviation of the white sensor noise on each measured joint (rad, m)."""

JOINT_OFFSET_STD: tuple[float, ...] = (3e-3, 3e-3, 3e-4, 3e-3, 3e-3, 0.0, 0.0)
"""Standard deviation of the constant per-trial offset of each joint (rad, m)."""


def trial_joint_offsets(seed: int, trial: int, std: Sequence[float] = JOINT_OFFSET_STD
                        ) -> dict[str, np.ndarray]:
    """The constant joint offsets of one trial, per arm (rad, m), seeded by (seed, trial): the
    mock driver of that trial gets them (``suture_trials``), and the replayed calibration
    trials use the same ones."""
    rng = np.random.default_rng([seed, trial])
    return {arm: rng.normal(0.0, std) for arm in ARMS}
