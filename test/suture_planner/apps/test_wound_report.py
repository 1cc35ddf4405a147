"""Wound files in and `suture-plan --wound` out (JSON and text)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from suture_planner.apps.cli import run
from suture_planner.apps.wound_report import load_wound_file
from suture_planner.core.errors import InvalidInputError

CONFIG = Path(__file__).resolve().parents[3] / "config"


def test_the_straight_example_is_read_in_mm():
    wound = load_wound_file(CONFIG / "wound_straight.yaml")
    assert wound.frame_id == "raven_base"
    assert wound.length_mm == pytest.approx(24.0, abs=1e-3)
    assert wound.spacing_mm == pytest.approx(6.0)
    assert wound.entry_exit_distance_mm[0] == pytest.approx(16.0)


def test_suture_plan_wound_json_has_the_documented_keys(capsys):
    assert run(["--wound", str(CONFIG / "wound_straight.yaml"), "--json"]) == 0
    answer = json.loads(capsys.readouterr().out)
    assert answer["success"] is True
    assert answer["needle"]["name"]
    assert len(answer["stitches"]) == 4
    for stitch in answer["stitches"]:
        assert {"index", "frame", "feasible", "reachable", "reason", "center_mm",
                "parameters"} <= set(stitch)
        assert stitch["reachable"] and stitch["reason"] == ""
    assert answer["cost"] == pytest.approx(sum(s["cost"] for s in answer["stitches"]))


def test_a_bad_wound_file_names_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("points: [[0, 0, 0], [0, 0.01, 0]]\nnormal: [0, 0, 1]\ntissue_angle: 3.0\n"
                   "entry_exit_distance: 0.016\nwound_width: 0.005\nspacing: -0.01\n")
    assert run(["--wound", str(bad)]) == 2
    assert "wound.spacing" in capsys.readouterr().err
    bad.write_text("points: [[0, 0, 0]]\nnormals: [0, 0, 1]\n")
    with pytest.raises(InvalidInputError, match=r"wound\.normals"):
        load_wound_file(bad)


@pytest.mark.parametrize(("name", "stitches"), [("wound_straight.yaml", 4),
                                                ("wound_curved.yaml", 5)])
def test_both_example_wounds_are_executable_on_the_raven(name, stitches):
    from suture_planner.core.paper import PAPER_CONSTRAINTS
    from suture_planner.core.wound_planner import plan_wound

    result = plan_wound(load_wound_file(CONFIG / name), constraints=PAPER_CONSTRAINTS)
    assert result.success, result.message
    assert len(result.stitches) == stitches
    assert all(s.reachable for s in result.stitches)
