"""Table I: statistics, the three file formats, the paper columns, the figures."""

import csv
import io
import json
import math
import statistics

import numpy as np
import pytest

from suture_planner.apps.trials.table import (
    TableI,
    TipPath,
    plot_distributions,
    plot_tip_paths,
)
from suture_planner.core.measurement import measure, suture_plane
from suture_planner.core.model import PARAMETER_NAMES, SutureParameters
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_TABLE_I, PAPER_TISSUE
from suture_planner.core.trajectory import generate_needle_trajectory

PAPER = PAPER_TISSUE
PNG = b"\x89PNG"


def random_trials(count: int, seed: int = 0) -> list[SutureParameters]:
    rng = np.random.default_rng(seed)
    centre = np.array([1.9, 4.5, 9.0, 0.2, 1.9, 4.5])
    return [SutureParameters(*(centre + rng.normal(0.0, 0.3, 6))) for _ in range(count)]


@pytest.fixture(scope="module")
def paper_plan():
    return plan(PAPER)


def test_columns_are_ideal_plan_and_sample_statistics(paper_plan):
    trials = random_trials(5)
    table = TableI.from_trials(PAPER, paper_plan.parameters, trials)
    assert table.desired == SutureParameters.ideal(PAPER)
    assert table.simulation == paper_plan.parameters
    for name in PARAMETER_NAMES:
        column = [getattr(t, name) for t in trials]
        assert getattr(table.experiment_mean, name) == pytest.approx(statistics.mean(column))
        assert getattr(table.experiment_std, name) == pytest.approx(statistics.stdev(column))
    assert table.labels == tuple(f"trial {i}" for i in range(5))


def test_markdown_has_every_parameter_and_the_paper_columns(paper_plan):
    trials = random_trials(3)
    table = TableI.from_trials(PAPER, paper_plan.parameters, trials)
    lines = table.to_markdown().strip().splitlines()
    assert len(lines) == 2 + len(PARAMETER_NAMES)
    assert "experiment (n = 3)" in lines[0]
    assert f"paper experiment (n = {PAPER_TABLE_I.trials})" in lines[0]
    for line, name in zip(lines[2:], PARAMETER_NAMES, strict=True):
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        assert cells[0] == name
        assert float(cells[3]) == pytest.approx(getattr(paper_plan.parameters, name), abs=5e-4)
        mean, std = (float(v) for v in cells[4].split("±"))
        assert mean == pytest.approx(getattr(table.experiment_mean, name), abs=5e-4)
        assert std == pytest.approx(getattr(table.experiment_std, name), abs=5e-4)
        paper_mean = getattr(PAPER_TABLE_I.experiment_mean, name)
        paper_std = getattr(PAPER_TABLE_I.experiment_std, name)
        assert cells[7] == f"{paper_mean:.2f} ± {paper_std:.2f}"


def test_csv_and_json_carry_the_same_numbers(paper_plan, tmp_path):
    trials = random_trials(4, seed=1)
    table = TableI.from_trials(PAPER, paper_plan.parameters, trials, [f"t{i}" for i in range(4)])
    paths = table.write(tmp_path / "out")
    assert {p.name for p in paths.values()} == {"table1.md", "table1.csv", "table1.json"}
    rows = list(csv.DictReader(io.StringIO(paths["csv"].read_text())))
    document = json.loads(paths["json"].read_text())
    assert [row["parameter"] for row in rows] == list(PARAMETER_NAMES)
    for row in rows:
        name = row["parameter"]
        assert float(row["experiment_mean"]) == pytest.approx(
            document["experiment"]["mean"][name], rel=1e-12)
        assert float(row["paper_experiment_std"]) == document["paper"]["experiment"]["std"][name]
        assert float(row["desired"]) == document["desired"][name]
    assert [t["label"] for t in document["trials"]] == ["t0", "t1", "t2", "t3"]
    assert document["trials"][2]["d_h"] == trials[2].d_h
    assert document["experiment"]["std_ddof"] == 1


def test_one_trial_has_no_spread(paper_plan):
    table = TableI.from_trials(PAPER, paper_plan.parameters, random_trials(1))
    assert all(math.isnan(v) for v in table.experiment_std.as_dict().values())
    assert "± n/a" in table.to_markdown()
    assert json.loads(json.dumps(table.to_json()))["experiment"]["std"]["e_in"] is None


def test_invalid_tables_raise(paper_plan):
    with pytest.raises(ValueError, match="at least one"):
        TableI.from_trials(PAPER, paper_plan.parameters, [])
    with pytest.raises(ValueError, match="labels"):
        TableI.from_trials(PAPER, paper_plan.parameters, random_trials(2), ["only one"])


def test_figures_are_written(paper_plan, tmp_path):
    tip = suture_plane(generate_needle_trajectory(paper_plan).tip_positions())
    shifted = tip + np.array([0.3, -0.2])
    trials = [TipPath("exact", tip, measure(PAPER, tip)),
              TipPath("shifted", shifted, measure(PAPER, shifted)),
              TipPath("failed", tip[:10], None)]
    table = TableI.from_trials(PAPER, paper_plan.parameters,
                               [t.measurement.parameters for t in trials[:2]])
    for written in (plot_distributions(table, tmp_path / "d.png"),
                    plot_tip_paths(PAPER, tip, trials, tmp_path / "sub" / "p.png")):
        assert written.read_bytes().startswith(PNG)
        assert written.stat().st_size > 10_000
