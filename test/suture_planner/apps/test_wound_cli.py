"""suture-wound and suture-phantom: the printed wound is a wound file; bad clouds are refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from suture_planner.apps import phantom_cli, wound_cli
from suture_planner.core.error_model import ErrorModel
from suture_planner.ros.conversions import wound_from_mapping


@pytest.fixture(scope="module")
def phantom(tmp_path_factory):
    out = tmp_path_factory.mktemp("phantom") / "wound.ply"
    assert phantom_cli.run(["--out", str(out), "--points", "30000", "--seed", "2"]) == 0
    return out


def test_the_json_is_a_wound_file_with_edges_and_uncertainty(phantom, capsys, tmp_path):
    plot = tmp_path / "wound.png"
    assert wound_cli.run(["--cloud", str(phantom), "--json", "--plot", str(plot)]) == 0
    mapping = json.loads(capsys.readouterr().out)
    assert set(mapping["uncertainty"]) == {"tissue_angle_std", "wound_width_std", "line_rms"}
    assert len(mapping["edges"]["entry"]) == len(mapping["points"])
    assert mapping["entry_exit_distance"] == pytest.approx(0.016)
    wound = wound_from_mapping(mapping)
    assert 20.0 < wound.length_mm < 26.0
    assert np.degrees(np.mean(wound.tissue_angle)) == pytest.approx(144.0, abs=2.0)
    assert plot.stat().st_size > 10_000


def test_the_measured_error_model_is_written_for_suture_plan(phantom, tmp_path, capsys):
    out = tmp_path / "error_model.yaml"
    assert wound_cli.run(["--cloud", str(phantom), "--error-model-out", str(out)]) == 0
    capsys.readouterr()
    model = ErrorModel.load(out)
    assert 0 < model.tissue_angle_std < ErrorModel().tissue_angle_std
    assert 0 < model.wound_width_std < 0.3 and 0 < model.wound_position_std < 0.3
    assert model.grasp_position_std == ErrorModel().grasp_position_std


def test_bad_clouds_end_with_a_message(tmp_path, capsys):
    np.save(tmp_path / "flat.npy", np.column_stack((np.random.default_rng(0).uniform(
        -0.01, 0.01, (5000, 2)), np.zeros(5000))))
    assert wound_cli.run(["--cloud", str(tmp_path / "flat.npy")]) == wound_cli.EXIT_NO_WOUND
    assert "no gap" in capsys.readouterr().err
    (tmp_path / "notes.ply").write_text("not a cloud")
    assert wound_cli.run(["--cloud", str(tmp_path / "notes.ply")]) == 2
    assert "cannot read a point cloud" in capsys.readouterr().err
    assert wound_cli.run(["--cloud", str(tmp_path / "missing.ply")]) == 1
