"""`suture-plan --wound` with its prediction, `--robust`, and the flags a wound refuses."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from suture_planner.apps.cli import run

STRAIGHT = str(Path(__file__).resolve().parents[3] / "config" / "wound_straight.yaml")
PARAMETERS = {"beta_in", "e_in", "d_h", "s_n", "beta_out", "e_out"}


@pytest.fixture(scope="module")
def robust_answer() -> dict:
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert run(["--wound", STRAIGHT, "--robust", "--min-success", "0.9", "--json"]) == 0
    return json.loads(out.getvalue())


def test_the_json_carries_the_wound_and_every_stitchs_prediction(robust_answer):
    answer = robust_answer
    assert 0.0 < answer["success_probability"] <= 1.0
    assert len(answer["spacing_std_mm"]) == len(answer["stitches"]) - 1
    assert all(v >= 0.0 for v in answer["spacing_std_mm"])
    for stitch in answer["stitches"]:
        assert set(stitch["predicted_std"]) == PARAMETERS
        assert "grasp_switching" in stitch["constraint_probability"]
        assert stitch["success_probability"] >= 0.9
    robust = answer["robust"]
    assert robust["reached"] and robust["scope"] == "stitch" and robust["min_success"] == 0.9
    assert robust["nominal_min_stitch_probability"] < 0.9  # --robust changed the plan


def test_the_text_report_says_how_sure_the_wound_is(capsys):
    assert run(["--wound", STRAIGHT]) == 0
    out = capsys.readouterr().out
    assert "P(every stitch succeeds)" in out and "spacing error std" in out
    assert out.count("P(success)") == 4


@pytest.mark.parametrize(("flags", "named"), [
    (["--robust", "--min-success", "1"], "min_success"),
    (["--robust", "--min-success", "0"], "min_success"),
    (["--robust", "--min-success", "1.2"], "min_success"),
    (["--min-success", "0.9"], "--robust"),
    (["--whole-wound"], "--robust"),
    (["--robust", "--mode", "continuous"], "catalogue"),
    (["--tissue-angle-deg", "150"], "--tissue-angle-deg"),
    (["--plot", "wound.png"], "--plot"),
    (["--compare-paper"], "--compare-paper"),
])
def test_what_a_wound_cannot_honour_is_refused_with_a_message(flags, named, capsys):
    assert run(["--wound", STRAIGHT, *flags]) == 2
    assert named in capsys.readouterr().err


def test_whole_wound_without_a_wound_is_refused(capsys):
    assert run(["--whole-wound", "--robust"]) == 2
    assert "--wound" in capsys.readouterr().err
