"""suture_trials --executor crtk as a process: an arm disabled mid-stitch fails that trial with
the reason, and the run goes on with the next trial."""

from __future__ import annotations

from test.suture_planner.apps.trials.test_faults import Runner


def test_an_arm_disabled_mid_stitch_fails_that_trial_and_the_run_goes_on(tmp_path, ros):
    from crtk_msgs.msg import StringStamped

    out = tmp_path / "run"
    runner = Runner(out, "--trials", "2", "--no-noise", "--executor", "crtk")
    disable = ros.node.create_publisher(StringStamped, "/right/state_command", 10)
    assert ros.spin_until(lambda: runner.saw("trial 1/2: suturing"), timeout=240.0), (
        runner.stderr)
    ros.spin_until(lambda: False, timeout=0.5)
    disable.publish(StringStamped(string="disable"))
    status, stdout, stderr = runner.finish(timeout=400.0)
    assert status == 1, stderr
    assert "trial 00 failed: stitch: the right arm became DISABLED" in stderr
    assert "(n = 1)" in stdout, stderr
    assert stdout.rstrip().splitlines()[-1] == (
        "suture_trials: 1 of 2 trials completed, 0 retried, 1 failed")
