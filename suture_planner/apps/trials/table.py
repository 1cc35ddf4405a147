"""Table I of recorded trials: desired, simulated and measured suture parameters, beside the paper.

Columns, as in the paper's Table I: *desired* (the suturing guidelines' ideal for the tissue,
:meth:`SutureParameters.ideal`), *simulation* (the plan's prediction) and *experiment* (mean ±
sample standard deviation, ddof = 1, over the measured trials), each beside the paper's published
value (:data:`PAPER_TABLE_I`). Written as Markdown, CSV and JSON, with two figures: the
distribution of every parameter over the trials, and the tip paths over the planned one. No ROS.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from suture_planner.apps.plot import (
    COLOURS,
    PARAMETER_TITLES,
    TRIAL_COLOURS,
    X_LABEL,
    Y_LABEL,
    _draw_tissue,
)
from suture_planner.core.measurement import Measurement
from suture_planner.core.model import (
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    SutureParameters,
    TissueGeometry,
)
from suture_planner.core.paper import PAPER_TABLE_I, PaperTable
from suture_planner.core.trajectory import Phase


def _array(parameters: SutureParameters) -> np.ndarray:
    return np.array([getattr(parameters, name) for name in PARAMETER_NAMES], dtype=float)


def _parameters(values: np.ndarray) -> SutureParameters:
    return SutureParameters(*(float(v) for v in values))


def _json_number(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


@dataclass(frozen=True)
class TableI:
    """Our Table I: desired, simulation and per-trial measured parameters (mm, rad)."""

    desired: SutureParameters
    simulation: SutureParameters
    trials: tuple[SutureParameters, ...]
    labels: tuple[str, ...]
    paper: PaperTable = PAPER_TABLE_I

    def __post_init__(self) -> None:
        if not self.trials:
            raise ValueError("Table I needs at least one measured trial")
        if len(self.labels) != len(self.trials):
            raise ValueError(f"{len(self.labels)} labels for {len(self.trials)} trials")

    @classmethod
    def from_trials(cls, tissue: TissueGeometry, simulation: SutureParameters,
                    trials: Sequence[SutureParameters],
                    labels: Sequence[str] | None = None) -> TableI:
        """Table of ``trials`` measured on ``tissue``, whose plan predicted ``simulation``."""
        labels = tuple(labels) if labels is not None else tuple(
            f"trial {i}" for i in range(len(trials)))
        return cls(SutureParameters.ideal(tissue), simulation, tuple(trials), labels)

    @property
    def values(self) -> np.ndarray:
        """Measured parameters, (trials, 6) in :data:`PARAMETER_NAMES` order."""
        return np.array([_array(trial) for trial in self.trials])

    @property
    def experiment_mean(self) -> SutureParameters:
        return _parameters(self.values.mean(axis=0))

    @property
    def experiment_std(self) -> SutureParameters:
        """Sample standard deviation (ddof = 1); NaN for a single trial."""
        if len(self.trials) < 2:
            return _parameters(np.full(len(PARAMETER_NAMES), math.nan))
        return _parameters(self.values.std(axis=0, ddof=1))

    def rows(self) -> list[dict[str, float | str | int]]:
        """One record per parameter with every column, in :data:`PARAMETER_NAMES` order."""
        columns = {
            "desired": self.desired, "simulation": self.simulation,
            "experiment_mean": self.experiment_mean, "experiment_std": self.experiment_std,
            "paper_desired": self.paper.desired, "paper_simulation": self.paper.simulation,
            "paper_experiment_mean": self.paper.experiment_mean,
            "paper_experiment_std": self.paper.experiment_std,
        }
        return [{"parameter": name, "unit": PARAMETER_UNITS[name], "trials": len(self.trials),
                 "paper_trials": self.paper.trials,
                 **{column: float(getattr(values, name)) for column, values in columns.items()}}
                for name in PARAMETER_NAMES]

    def to_markdown(self) -> str:
        def pm(mean: float, std: float, digits: int) -> str:
            spread = "n/a" if math.isnan(std) else f"{std:.{digits}f}"
            return f"{mean:.{digits}f} ± {spread}"

        n, n_paper = len(self.trials), self.paper.trials
        lines = [
            f"| parameter | unit | desired | simulation | experiment (n = {n}) | paper desired "
            f"| paper simulation | paper experiment (n = {n_paper}) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for row in self.rows():
            lines.append(
                f"| {row['parameter']} | {row['unit']} | {row['desired']:.3f} "
                f"| {row['simulation']:.3f} "
                f"| {pm(row['experiment_mean'], row['experiment_std'], 3)} "
                f"| {row['paper_desired']:.2f} | {row['paper_simulation']:.2f} "
                f"| {pm(row['paper_experiment_mean'], row['paper_experiment_std'], 2)} |")
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        rows = self.rows()
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        return buffer.getvalue()

    def to_json(self) -> dict:
        """Every column and every trial; NaN (std of one trial) becomes null."""
        def numbers(parameters: SutureParameters) -> dict[str, float | None]:
            return {k: _json_number(v) for k, v in parameters.as_dict().items()}

        return {
            "parameters": list(PARAMETER_NAMES),
            "units": PARAMETER_UNITS,
            "desired": numbers(self.desired),
            "simulation": numbers(self.simulation),
            "experiment": {"trials": len(self.trials), "mean": numbers(self.experiment_mean),
                           "std": numbers(self.experiment_std), "std_ddof": 1},
            "trials": [{"label": label, **numbers(trial)}
                       for label, trial in zip(self.labels, self.trials, strict=True)],
            "paper": {"source": "Aghajani Pedram et al. 2017, Table I",
                      "trials": self.paper.trials,
                      "desired": numbers(self.paper.desired),
                      "simulation": numbers(self.paper.simulation),
                      "experiment": {"mean": numbers(self.paper.experiment_mean),
                                     "std": numbers(self.paper.experiment_std)}},
        }

    def write(self, directory: Path | str) -> dict[str, Path]:
        """Write ``table1.md``, ``table1.csv`` and ``table1.json`` into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        paths = {kind: directory / f"table1.{kind}" for kind in ("md", "csv", "json")}
        paths["md"].write_text(self.to_markdown())
        paths["csv"].write_text(self.to_csv())
        paths["json"].write_text(json.dumps(self.to_json(), indent=2) + "\n")
        return paths


def _half_line(ax, x: float, y: float, colour: str, style: str, label: str | None) -> None:
    """A reference value drawn across one half of a panel (ours at x = 0, paper at x = 1)."""
    ax.hlines(y, x - 0.45, x + 0.45, colors=colour, linestyles=style, lw=1.8, label=label)


def plot_distributions(table: TableI, path: Path | str) -> Path:
    """One panel per parameter, ours on the left and the paper's on the right: the trials,
    the experiment's mean ± std, the desired value and the simulation (the plan's prediction)."""
    values = table.values
    ours = {"desired": _array(table.desired), "simulation": _array(table.simulation),
            "mean": _array(table.experiment_mean), "std": _array(table.experiment_std)}
    paper = {"desired": _array(table.paper.desired), "simulation": _array(table.paper.simulation),
             "mean": _array(table.paper.experiment_mean),
             "std": _array(table.paper.experiment_std)}
    fig, axes = plt.subplots(1, len(PARAMETER_NAMES), figsize=(3.1 * len(PARAMETER_NAMES), 4.6),
                             layout="constrained")
    jitter = np.linspace(-0.2, 0.2, len(values)) if len(values) > 1 else np.zeros(1)
    for i, (ax, name) in enumerate(zip(axes, PARAMETER_NAMES, strict=True)):
        first = i == 0
        ax.plot(jitter - 0.1, values[:, i], "o", color=COLOURS["trials"], mec="k", mew=0.5,
                label="trials (ours)" if first else None)
        for x, column, colour, who in ((0.0, ours, COLOURS["needle"], "ours"),
                                       (1.0, paper, COLOURS["paper"], "paper")):
            _half_line(ax, x, column["desired"][i], COLOURS["desired"], "--",
                       "desired" if first and who == "ours" else None)
            _half_line(ax, x, column["simulation"][i], COLOURS["simulation"], ":",
                       "simulation (planned)" if first and who == "ours" else None)
            ax.errorbar(x + 0.25, column["mean"][i], yerr=np.nan_to_num(column["std"][i]),
                        fmt="s", color=colour, capsize=4, ms=7,
                        label=f"experiment mean ± std ({who})" if first else None)
        ax.set_xticks([0.0, 1.0], [f"ours (n = {len(values)})",
                                   f"paper (n = {table.paper.trials})"])
        ax.set_xlim(-0.55, 1.55)
        ax.set_title(PARAMETER_TITLES[name].rsplit(" ", 1)[0].capitalize())
        ax.set_ylabel(f"{PARAMETER_TITLES[name]} [{PARAMETER_UNITS[name]}]")
        ax.grid(alpha=0.3, axis="y")
    fig.legend(loc="outside lower center", ncol=6, fontsize=8)
    fig.suptitle(f"Table I: the six suture parameters over {len(values)} trial(s), ours beside "
                 "Aghajani Pedram et al. 2017. Circles: single trials; squares: mean, bar: ± "
                 "sample std; dashed: desired; dotted: the plan's prediction.", fontsize=9)
    return _save(fig, path)


@dataclass(frozen=True)
class TipPath:
    """A trial's tip path in the suture plane (N, 2, mm) and its measurement (None: failed)."""

    label: str
    points: np.ndarray
    measurement: Measurement | None


def _mark_segment(ax, points: np.ndarray, name: str) -> None:
    """Label a straight segment of the planned path with its name and direction."""
    if len(points) < 2:
        return
    start, end = points[0], points[-1]
    ax.annotate("", xy=end, xytext=start, arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5))
    middle = 0.5 * (start + end)
    ax.annotate(name, middle, xytext=(-8, 0), textcoords="offset points", ha="right",
                va="center", fontsize=9, fontweight="bold")


def plot_tip_paths(tissue: TissueGeometry, planned: np.ndarray, trials: Sequence[TipPath],
                   path: Path | str, planned_phase: np.ndarray | None = None) -> Path:
    """Every trial's tip path over the planned one, with the tissue and the wound; with
    ``planned_phase`` (a Phase per planned sample) the approach and retract are marked."""
    fig, ax = plt.subplots(figsize=(9, 7), layout="constrained")
    reach = max(1.5 * tissue.entry_exit_distance, 10.0)
    points = np.vstack([planned, *(trial.points for trial in trials)])
    bottom = min(points[:, 1].min(), 0.0) - 2.0
    _draw_tissue(ax, SimpleNamespace(tissue=tissue), reach, bottom)  # plot.py reads .tissue
    ax.plot(planned[:, 0], planned[:, 1], color=COLOURS["planned"], lw=3, label="planned tip path")
    if planned_phase is not None:
        phase = np.asarray(planned_phase)
        _mark_segment(ax, planned[phase == Phase.APPROACH], "approach")
        _mark_segment(ax, planned[phase == Phase.RELEASE], "retract")
    for i, trial in enumerate(trials):
        colour = TRIAL_COLOURS[i % len(TRIAL_COLOURS)]
        ax.plot(trial.points[:, 0], trial.points[:, 1], color=colour, lw=1.2, label=trial.label)
        if trial.measurement is not None:
            ax.plot(*np.stack([trial.measurement.entry_point, trial.measurement.exit_point]).T,
                    "o", color=colour, mec="k", mew=0.8, ms=6)
    ax.plot([], [], "o", color="w", mec="k", mew=0.8, ms=6,
            label="measured entry / exit\n(in the trial's colour)")
    ax.set_xlim(-reach, reach)
    ax.set_ylim(bottom, max(points[:, 1].max(), 0.0) + 2.0)
    ax.set_aspect("equal")
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(Y_LABEL)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("Needle tip paths in the suture plane: planned (black) and measured per trial")
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path | str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
