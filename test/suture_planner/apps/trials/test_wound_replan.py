"""suture_trials --wound --replan end to end: a stitch lands 1 mm off, the next is replanned.

Planner (in-process), IK node and mock driver processes, one recorded bag of a short wound of
two stitches. The driving arm carries a constant joint offset chosen to move the stitch's bite
1 mm along the wound line, noise off: the second stitch must land one spacing from where the
first landed (within 0.1 mm), and the bag must hold the replan with its reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from suture_planner.apps.trials.analyze import main as analyze_main
from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.run import TrialOptions, main
from suture_planner.apps.trials.wound_outcome import read_wound_trial
from suture_planner.apps.trials.wound_replan import REPLAN_TOPIC
from suture_planner.apps.trials.wound_trial import WOUND_RESPONSE, run_wound_trials
from suture_planner.core.paper import PAPER_CONSTRAINTS, PAPER_TISSUE
from suture_planner.core.reachability import RobotCell
from suture_planner.core.wound import Wound
from suture_planner.core.wound_planner import plan_wound
from suture_planner.core.wound_prediction import stitch_robot_map

FAST = {"angular_speed": math.radians(90.0), "approach_speed": 0.02, "handoff_dwell": 0.2}
SPACING_MM = 6.0
# Two stitches 6 mm apart, centred on the straight example's line (config/wound_straight.yaml).
_FIRST, _LAST = np.array([39.124, 0.0, -124.929]), np.array([60.876, 0.0, -135.071])
_ALONG = (_LAST - _FIRST) / np.linalg.norm(_LAST - _FIRST)
START, END = 0.5 * (_FIRST + _LAST) - 4.5 * _ALONG, 0.5 * (_FIRST + _LAST) + 4.5 * _ALONG
WOUND = Wound(points_mm=np.array([START, END]), normal=[0.422618, 0.0, 0.906308],
              tissue_angle=PAPER_TISSUE.tissue_angle, entry_exit_distance_mm=16.0,
              wound_width_mm=5.5, spacing_mm=SPACING_MM, end_margin_mm=1.5)


def one_mm_along_the_line() -> tuple[str, np.ndarray]:
    """The first stitch's driving arm and the joint offset moving its bite 1 mm along the line."""
    first = plan_wound(WOUND, constraints=PAPER_CONSTRAINTS, cell=RobotCell()).stitches[0]
    along = stitch_robot_map(first).along_line
    along[5:] = 0.0
    return first.driver_arm, along / float(along @ along)


@pytest.fixture(scope="module")
def replanned_bag(tmp_path_factory):
    arm, offset = one_mm_along_the_line()
    offsets = {"left": np.zeros(7), "right": np.zeros(7)}
    offsets[arm] = offset
    options = TrialOptions(trials=1, noise=False, replan=True, **FAST,
                           joint_offsets={a: tuple(v) for a, v in offsets.items()})
    (bag,) = run_wound_trials(options, WOUND, tmp_path_factory.mktemp("replan"), Progress())
    return bag


def test_the_second_stitch_lands_one_spacing_from_where_the_first_landed(replanned_bag):
    with BagReader(replanned_bag) as reader:
        (plan,) = [m.message for m in reader.messages([WOUND_RESPONSE])]
        (replan,) = [m.message for m in reader.messages([REPLAN_TOPIC])]
    assert plan.success and len(plan.stitches) == 2
    assert replan.success and "after stitch" in replan.message and "bias" in replan.message
    trial = read_wound_trial(replanned_bag)
    assert trial.replanned and all(trial.stitch_success)
    first, second = trial.bites_mm
    planned_first = plan.stitches[0].arc_position * 1e3
    assert abs(first - planned_first) > 0.7  # the offset moved it about 1 mm
    assert second - first == pytest.approx(SPACING_MM, abs=0.1)
    assert trial.spacing_error_mm[0] == pytest.approx(0.0, abs=0.1)


def test_suture_analyze_reports_the_wound_predicted_against_measured(replanned_bag, tmp_path):
    assert analyze_main([str(replanned_bag), "--out", str(tmp_path / "analysis")]) == 0
    report = (tmp_path / "analysis" / "wound.md").read_text()
    assert "**replanned** (1 wound trials)" in report
    assert "P(every stitch) predicted" in report and "predicted spacing std" in report


@pytest.mark.parametrize(("flags", "named"), [
    (["--replan"], "--wound"),
    (["--wound", "config/wound_straight.yaml", "--inject-errors"], "inject_errors"),
    (["--wound", "config/wound_straight.yaml", "--driver-arm", "left"], "driver_arm"),
    (["--min-success", "0.9"], "--robust"),
])
def test_flags_a_trial_cannot_honour_are_refused_before_anything_starts(flags, named, tmp_path,
                                                                         capsys):
    assert main([*flags, "--out", str(tmp_path / "runs")]) == 2
    assert named in capsys.readouterr().err
    assert not (tmp_path / "runs" / "logs").exists()  # no node was started
