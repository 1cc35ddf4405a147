"""suture_trials --wound end to end: planner, IK and mock driver processes, one recorded bag.

A noise-free trial of the straight example wound (4 stitches) must measure every stitch within
0.05 mm and 0.005 rad of its plan; the bag holds each stitch as a trial of its own, and the
analysis gives Table I per stitch and over all four.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from suture_planner.apps.trials.analyze import read_records
from suture_planner.apps.trials.bag_reader import BagReader
from suture_planner.apps.trials.progress import Progress
from suture_planner.apps.trials.run import MARKER, TrialOptions
from suture_planner.apps.trials.wound_analysis import WoundAnalysis, analyze_records
from suture_planner.apps.trials.wound_trial import WOUND_RESPONSE, run_wound_trials
from suture_planner.apps.wound_report import load_wound_file
from suture_planner.core.model import PARAMETER_NAMES

CONFIG = Path(__file__).resolve().parents[4] / "config"
FAST = {"angular_speed": math.radians(60.0), "approach_speed": 0.02, "handoff_dwell": 0.5}


@pytest.fixture(scope="module")
def wound_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("wound")
    wound = load_wound_file(CONFIG / "wound_straight.yaml")
    (bag,) = run_wound_trials(TrialOptions(trials=1, noise=False, **FAST), wound, out,
                              Progress())
    return bag


def test_every_stitch_of_a_noise_free_wound_trial_measures_as_planned(wound_bag):
    analysis = analyze_records(*read_records([wound_bag]))
    assert isinstance(analysis, WoundAnalysis)
    assert sorted(analysis.stitches) == [0, 1, 2, 3]
    for index, stitch in analysis.stitches.items():
        (trial,) = stitch.trials
        assert trial.measurement is not None, (index, trial.error)
        measured = trial.measurement.parameters.as_dict()
        predicted = trial.simulation.as_dict()
        for name in PARAMETER_NAMES:
            tolerance = 0.005 if name.startswith("beta") else 0.05
            assert measured[name] == pytest.approx(predicted[name], abs=tolerance), (index, name)
    assert analysis.pooled is not None and len(analysis.pooled.trials) == 4


def test_the_bag_holds_the_wound_plan_and_one_start_and_end_per_stitch(wound_bag, tmp_path):
    with BagReader(wound_bag) as reader:
        markers = [m.message for m in reader.messages([MARKER])]
        (plan,) = [m.message for m in reader.messages([WOUND_RESPONSE])]
    assert plan.success and len(plan.stitches) == 4
    starts = [m.trial_index for m in markers if m.event == m.EVENT_START]
    ends = [m.trial_index for m in markers if m.event == m.EVENT_END]
    assert starts == ends == [s.index for s in plan.stitches]
    assert all("driver_arm=" in m.note and "stitch=" in m.note for m in markers)
    analysis = analyze_records(*read_records([wound_bag]))
    paths = analysis.write(tmp_path)
    assert (tmp_path / "stitch_3" / "table1.md").is_file()
    assert "Stitch 0" in paths["wound"].read_text()
