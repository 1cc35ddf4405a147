"""CLI run as a subprocess (works before installation)."""

import json
import math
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
    (["--depth", "0"], "depth"),
    (["--entry-exit-distance", "0.016"], "entry_exit_distance"),
    (["--min-grasp-length", "-3"], "min_grasp_length"),
    (["--needle", "nope"], "needle_names"),
])
def test_bad_input_exits_2_naming_the_field(args, field):
    proc = run(*args)
    assert proc.returncode == 2
    assert field in proc.stderr and "error" in proc.stderr


def test_json_carries_the_prediction_and_robust_plans_reach_min_success():
    from suture_planner.core.model import CONSTRAINT_NAMES

    proc = run("--json")
    assert proc.returncode == 0, proc.stderr
    nominal = json.loads(proc.stdout)
    assert 0.3 <= nominal["success_probability"] <= 0.7
    assert set(nominal["predicted_std"]) == {"beta_in", "e_in", "d_h", "s_n", "beta_out",
                                             "e_out"}
    assert set(nominal["constraint_probability"]) == set(CONSTRAINT_NAMES)
    proc = run("--json", "--robust", "--min-success", "0.9")
    robust = json.loads(proc.stdout)
    assert robust["success_probability"] >= 0.9 and robust["robust"]["reached"]
    assert robust["cost"] >= nominal["cost"]


def test_the_report_prints_the_spread_and_a_bad_min_success_exits_2():
    proc = run()
    assert proc.returncode == 0, proc.stderr
    assert "P(success) = " in proc.stdout
    assert "Constraint probabilities below 1: grasp_switching" in proc.stdout
    proc = run("--robust", "--min-success", "2")
    assert proc.returncode == 2 and "min_success" in proc.stderr


def test_an_error_model_file_is_read_and_a_bad_one_refused(tmp_path):
    model = tmp_path / "errors.yaml"
    model.write_text("error_model:\n  grasp_position_std: 0.0\n  grasp_angle_std: 0.0\n")
    proc = run("--json", "--error-model", str(model))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["predicted_std"]["e_in"] > 0.0
    model.write_text("error_model:\n  grasp_angle_std: .nan\n")
    proc = run("--error-model", str(model))
    assert proc.returncode == 2 and "grasp_angle_std" in proc.stderr


def test_a_missing_catalogue_exits_1_naming_it():
    proc = run("--catalog", "/no/such.csv")
    assert proc.returncode == 1
    assert "catalog" in proc.stderr and "/no/such.csv" in proc.stderr


def test_plot_of_the_best_three_needles(tmp_path):
    png = tmp_path / "best.png"
    proc = run("--plot", str(png), "--plot-best", "3")
    assert proc.returncode == 0, proc.stderr
    assert png.stat().st_size > 10_000
    proc = run("--plot-best", "3")
    assert proc.returncode == 2 and "plot_best" in proc.stderr


# --- every flag reaches the setting its name says ------------------------------------------------

def _recorded_inputs(result) -> dict:
    """What a plan records of its inputs, flat (mm, rad)."""
    return {
        "tissue_angle": result.tissue.tissue_angle,
        "entry_exit_distance": result.tissue.entry_exit_distance,
        "wound_width": result.tissue.wound_width,
        "depth_target": result.tissue.depth_target,
        **{f"weights.{k}": v for k, v in vars(result.weights).items()},
        **{f"constraints.{k}": v for k, v in vars(result.constraints).items()},
        "mode": result.mode,
        "diameter_min": result.domain.diameter_min,
        "diameter_max": result.domain.diameter_max,
    }


def _plan_with(*flags: str):
    from suture_planner.apps.cli import _parser, problem_from_args
    from suture_planner.core.optimizer import plan

    problem = problem_from_args(_parser().parse_args(list(flags)))
    return plan(problem.tissue, weights=problem.weights, constraints=problem.constraints,
                mode=problem.mode, catalog=problem.catalog, needle_names=problem.needle_names,
                domain=problem.domain)


FLAG_SETTINGS = [
    (["--tissue-angle", "2.6"], {"tissue_angle": 2.6}),
    (["--tissue-angle-deg", "150"], {"tissue_angle": math.radians(150)}),
    (["--entry-exit-distance", "18"], {"entry_exit_distance": 18.0, "depth_target": 9.0}),
    (["--wound-width", "5"], {"wound_width": 5.0}),
    (["--depth", "7"], {"depth_target": 7.0}),
    *[([f"--{name.replace('_', '-')}-weight", "2.5"], {f"weights.{name}": 2.5})
      for name in ("entry_angle", "entry_error", "depth", "symmetry", "exit_angle",
                   "exit_error")],
    (["--min-grasp-length", "9"], {"constraints.min_grasp_length": 9.0}),
    (["--tissue-clearance", "7"], {"constraints.tissue_clearance": 7.0}),
    (["--mode", "continuous"], {"mode": "continuous"}),
    (["--diameter-min", "12"], {"diameter_min": 12.0}),
    (["--diameter-max", "60"], {"diameter_max": 60.0}),
]


@pytest.fixture(scope="module")
def default_inputs():
    return _recorded_inputs(_plan_with())


@pytest.mark.parametrize(("flags", "changed"), FLAG_SETTINGS, ids=lambda v: " ".join(v)
                         if isinstance(v, list) else "")
def test_each_flag_alone_changes_only_its_own_setting(flags, changed, default_inputs):
    recorded = _recorded_inputs(_plan_with(*flags))
    expected = {**default_inputs, **changed}
    assert recorded["mode"] == expected.pop("mode")
    assert {k: recorded[k] for k in expected} == pytest.approx(expected)


def test_the_needle_and_catalog_flags_reach_the_search(tmp_path):
    assert _plan_with("--needle", "Covidien C-17").needle.name == "Covidien C-17"
    catalog = tmp_path / "n.csv"
    catalog.write_text("name,shape,arc_length_mm\nOnly,1/2,45\n")
    assert _plan_with("--catalog", str(catalog)).needle.name == "Only"


def test_a_weight_in_a_config_file_is_a_weight_and_depth_is_the_depth(tmp_path):
    config = tmp_path / "case.yaml"
    config.write_text("depth: 7\ndepth_weight: 3\n")
    recorded = _recorded_inputs(_plan_with("--config", str(config)))
    assert recorded["depth_target"] == 7.0 and recorded["weights.depth"] == 3.0


def test_lengths_given_in_metres_get_the_hint():
    proc = run("--entry-exit-distance", "0.016", "--wound-width", "0.0055")
    assert proc.returncode == 2
    assert "entry_exit_distance" in proc.stderr and "looks like metres" in proc.stderr
    assert "16 mm" in proc.stderr
