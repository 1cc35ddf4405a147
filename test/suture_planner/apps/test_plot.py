"""The figures' style: distinct colour-blind-safe colours, no grey for data, named parameters."""

from __future__ import annotations

from matplotlib.colors import to_rgb

from suture_planner.apps.plot import COLOURS, PARAMETER_TITLES, TRIAL_COLOURS, plot_plan
from suture_planner.core.model import PARAMETER_NAMES
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_TISSUE


def _is_grey(colour: str) -> bool:
    r, g, b = to_rgb(colour)
    return max(r, g, b) - min(r, g, b) < 0.05 and 0.05 < r < 0.95


def test_planned_measured_and_every_trial_have_distinct_non_grey_colours():
    data = [COLOURS[role] for role in ("planned", "measured", "needle", "desired",
                                       "simulation", "paper", "trials")] + list(TRIAL_COLOURS)
    trial_and_plan = [COLOURS["planned"], *TRIAL_COLOURS]
    assert len(set(trial_and_plan)) == len(trial_and_plan) >= 9  # 8 trials + the plan
    assert not any(_is_grey(c) for c in data)


def test_every_parameter_has_a_name_in_words_with_its_symbol():
    assert set(PARAMETER_TITLES) == set(PARAMETER_NAMES)
    for name, title in PARAMETER_TITLES.items():
        assert name.split("_")[0] in title.replace("β", "beta") and " " in title


def test_the_stitch_figure_is_written(tmp_path):
    written = plot_plan(plan(PAPER_TISSUE), tmp_path / "stitch.png")
    assert written.stat().st_size > 20_000
