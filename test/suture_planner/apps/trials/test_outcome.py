"""The run report: counts, the last line and the exit status agree with the outcomes."""

from __future__ import annotations

from pathlib import Path

from suture_planner.apps.trials.outcome import (
    EXIT_COMPLETED,
    EXIT_NONE_COMPLETED,
    EXIT_SOME_FAILED,
    RunReport,
    Status,
    TransientTrialError,
    TrialFailedError,
    TrialOutcome,
)


def outcome(trial: int, status: Status, *reasons: str) -> TrialOutcome:
    return TrialOutcome(trial, Path(f"trial_{trial:02d}"), status, list(reasons))


def test_a_retried_trial_counts_as_completed_and_retried(tmp_path):
    report = RunReport([outcome(0, Status.COMPLETED),
                        outcome(1, Status.COMPLETED, "move to start goals: no answer"),
                        outcome(2, Status.FAILED, "mock_raven_node ended (signal 9)")])
    assert report.summary_line() == "suture_trials: 2 of 3 trials completed, 1 retried, 1 failed"
    assert report.exit_status == EXIT_SOME_FAILED
    assert report.completed_bags == [Path("trial_00"), Path("trial_01")]
    text = report.write(tmp_path).read_text()
    assert "trial 01: completed after a retry (move to start goals: no answer)" in text
    assert "trial 02: failed: mock_raven_node ended (signal 9)" in text


def test_exit_status_all_completed_and_none_completed():
    assert RunReport([outcome(0, Status.COMPLETED)]).exit_status == EXIT_COMPLETED
    failed_twice = outcome(0, Status.FAILED, "stale stamp", "stale stamp again")
    assert failed_twice.retried
    report = RunReport([failed_twice, outcome(1, Status.INTERRUPTED)])
    assert report.exit_status == EXIT_NONE_COMPLETED
    assert report.summary_line() == (
        "suture_trials: 0 of 2 trials completed, 1 retried, 1 failed, 1 interrupted")


def test_only_transient_failures_are_worth_a_retry():
    assert TransientTrialError("x").transient and not TrialFailedError("x").transient
