"""Replayed calibration trials: the s_n row compares the same signed quantity on both sides."""

import math

import numpy as np
import pytest

from suture_planner.apps.trials.calibration import calibrate
from suture_planner.apps.trials.replay_calibration import replay_trial
from suture_planner.core.error_model import ErrorModel

TRIALS = 24
S_N = 3  # index of s_n in PARAMETER_NAMES


@pytest.fixture(scope="module")
def replayed():
    return [replay_trial(trial, seed=1, robust=False, model=ErrorModel())
            for trial in range(TRIALS)]


def test_the_measured_centre_falls_either_side_of_the_plan(replayed):
    centres = np.array([r.measured.s_n for r in replayed if r.measured is not None])
    assert len(centres) == TRIALS
    assert centres.min() < 0.0 < centres.max()  # signed, as the prediction's s_n
    assert all(r.predicted.parameters.s_n == pytest.approx(0.0, abs=1e-9) for r in replayed)


def test_the_s_n_row_measures_what_was_predicted(replayed):
    c = calibrate("nominal", [r.predicted for r in replayed], [r.measured for r in replayed],
                  [r.margins for r in replayed])
    # A folded |x| would sit about 0.8 std above the plan's centre: here within 3 standard
    # errors of it, and its spread within the page's factor [0.7, 1.4].
    standard_error = c.predicted_std[S_N] / math.sqrt(c.trials)
    assert abs(c.measured_mean[S_N] - c.planned_mean[S_N]) < 3.0 * standard_error
    assert 0.7 <= c.measured_std[S_N] / c.predicted_std[S_N] <= 1.4
