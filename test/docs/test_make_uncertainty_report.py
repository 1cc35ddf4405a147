"""docs/make_uncertainty_report.py: a run's retried and failed trials reach the page, the
header names the command, and an unreadable bag is listed rather than ending the report."""

from __future__ import annotations

from pathlib import Path

from docs.make_uncertainty_report import calibrate_run, main, run_outcomes
from suture_planner.apps.trials.outcome import RunReport, Status, TrialOutcome


def test_retried_and_failed_trials_of_a_run_are_named_with_their_reasons(tmp_path):
    report = RunReport([
        TrialOutcome(0, tmp_path / "trial_00"),
        TrialOutcome(1, tmp_path / "trial_01", Status.COMPLETED, ["stitch: no answer in 60 s"]),
        TrialOutcome(2, tmp_path / "trial_02", Status.FAILED, ["plan refused: no needle"]),
    ])
    report.write(tmp_path)
    summary, *unusual = run_outcomes(tmp_path)
    assert summary == "2 of 3 trials completed, 1 retried, 1 failed"
    assert unusual == ["trial 01: completed after a retry (stitch: no answer in 60 s)",
                       "trial 02: failed: plan refused: no needle"]


def test_a_run_without_its_report_says_it_was_cut_short(tmp_path):
    assert "cut short" in run_outcomes(tmp_path)[0]


def test_an_unreadable_bag_is_listed_as_skipped(tmp_path):
    bag = tmp_path / "trial_00"
    bag.mkdir()
    (bag / "trial_00.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\xbf" * 64)
    calibration, skipped = calibrate_run("nominal", [bag])
    assert calibration is None
    assert any("trial_00" in note for note in skipped)


def test_the_page_header_names_the_command_that_made_it(tmp_path: Path):
    page = tmp_path / "uncertainty.md"
    assert main(["--trials", "0", "--replay", "2", "--page", str(page), "--other-seeds",
                 "3"]) == 0
    text = page.read_text()
    assert (f"Produced by `python docs/make_uncertainty_report.py --trials 0 --replay 2 "
            f"--page {page} --other-seeds 3` (seed 1)") in text
    assert "### Replayed through the kinematics, 2 trials per side" in text
    assert "\n| 3 | " in text  # the other seed's row
    assert "P(success) predicted" in text
    assert (tmp_path / "img" / "uncertainty_replay.png").stat().st_size > 0
