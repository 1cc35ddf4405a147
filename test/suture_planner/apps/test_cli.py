"""CLI run as a subprocess (works before installation)."""

import json
import subprocess
import sys

import pytest


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "suture_planner.apps.cli", *args],
                          capture_output=True, text=True, timeout=120, cwd=cwd)


def test_default_is_paper_case_json():
    proc = run("--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["needle"]["name"] == "Ethicon CTX"
    assert set(out["needle"]) >= {"name", "shape", "diameter_mm", "arc_length_mm"}
    assert set(out["center_mm"]) == {"s0", "l0"}
    assert set(out["parameters"]) == {"beta_in", "e_in", "d_h", "s_n", "beta_out", "e_out"}
    assert out["feasible"] is True and "grasp_switching" in out["active_constraints"]
    assert out["cost"] > 0


def test_report_plot_and_config(tmp_path):
    config = tmp_path / "case.yaml"
    config.write_text("tissue_angle_deg: 150\nentry_exit_distance: 14\nwound_width: 4\n"
                      "mode: continuous\n")
    png = tmp_path / "plan.png"
    proc = run("--config", str(config), "--plot", str(png), "--compare-paper")
    assert proc.returncode == 0, proc.stderr
    assert "continuous" in proc.stdout and "| beta_in |" in proc.stdout
    assert png.stat().st_size > 10_000


def test_needle_restriction_and_catalog_file(tmp_path):
    cat = tmp_path / "n.csv"
    cat.write_text("name,shape,arc_length_mm\nBig,1/2,60\nMid,1/2,40\n")
    proc = run("--catalog", str(cat), "--needle", "Big", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["needle"]["name"] == "Big"


@pytest.mark.parametrize(("args", "field"), [
    (["--wound-width", "16"], "wound_width"),
    (["--tissue-angle", "4"], "tissue_angle"),
    (["--entry-exit-distance", "nan"], "entry_exit_distance"),
    (["--depth-weight", "-1"], "depth"),
    (["--min-grasp-length", "-3"], "min_grasp_length"),
    (["--needle", "nope"], "needle_names"),
])
def test_bad_input_exits_2_naming_the_field(args, field):
    proc = run(*args)
    assert proc.returncode == 2
    assert field in proc.stderr and "error" in proc.stderr


def test_a_missing_catalogue_exits_1_naming_it():
    proc = run("--catalog", "/no/such.csv")
    assert proc.returncode == 1
    assert "catalog" in proc.stderr and "/no/such.csv" in proc.stderr
