"""The trial runner's progress lines (a non-terminal stream: one line per change)."""

from __future__ import annotations

import io

from suture_planner.apps.trials.progress import Progress


def test_a_new_trial_does_not_show_the_last_step_of_the_one_before():
    stream = io.StringIO()
    progress = Progress(stream)
    progress.start_trial(0, 3)
    progress.step("suturing")
    progress.start_trial(1, 3)
    progress.step("starting the driver")
    lines = stream.getvalue().splitlines()
    assert lines[-2].endswith("trial 2/3: ") and "suturing" not in lines[-2]
    assert lines[-1].endswith("trial 2/3: starting the driver")
    assert lines[1].endswith("trial 1/3: suturing")
