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

from suture_planner.apps.plot import _draw_tissue
from suture_planner.core.measurement import Measurement
from suture_planner.core.model import (
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    SutureParameters,
    TissueGeometry,
)
from suture_planner.core.paper import PAPER_TABLE_I, PaperTable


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


def plot_distributions(table: TableI, path: Path | str) -> Path:
    """One panel per parameter: the trials, their mean ± std, desired, simulation, paper."""
    values = table.values
    mean, std = _array(table.experiment_mean), _array(table.experiment_std)
    desired, simulation = _array(table.desired), _array(table.simulation)
    paper_mean, paper_std = _array(table.paper.experiment_mean), _array(table.paper.experiment_std)
    fig, axes = plt.subplots(1, len(PARAMETER_NAMES), figsize=(3.0 * len(PARAMETER_NAMES), 4.2))
    jitter = np.linspace(-0.12, 0.12, len(values)) if len(values) > 1 else np.zeros(1)
    for i, (ax, name) in enumerate(zip(axes, PARAMETER_NAMES, strict=True)):
        ax.plot(jitter, values[:, i], "o", color="tab:blue", alpha=0.7, label="trials")
        ax.errorbar(0.3, mean[i], yerr=np.nan_to_num(std[i]), fmt="s", color="tab:blue",
                    capsize=4, label="experiment mean ± std")
        ax.errorbar(1.0, paper_mean[i], yerr=paper_std[i], fmt="s", color="tab:orange",
                    capsize=4, label="paper experiment mean ± std")
        ax.axhline(desired[i], color="tab:green", ls="--", lw=1.2, label="desired")
        ax.axhline(simulation[i], color="tab:purple", ls=":", lw=1.5, label="simulation (plan)")
        ax.set_xticks([0.15, 1.0], ["ours", "paper"])
        ax.set_xlim(-0.4, 1.4)
        ax.set_title(f"{name} ({PARAMETER_UNITS[name]})")
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Table I parameters over {len(values)} trial(s)")
    fig.tight_layout()
    return _save(fig, path)


@dataclass(frozen=True)
class TipPath:
    """A trial's tip path in the suture plane (N, 2, mm) and its measurement (None: failed)."""

    label: str
    points: np.ndarray
    measurement: Measurement | None


def plot_tip_paths(tissue: TissueGeometry, planned: np.ndarray, trials: Sequence[TipPath],
                   path: Path | str) -> Path:
    """Every trial's tip path over the planned one, with the tissue and the wound."""
    fig, ax = plt.subplots(figsize=(8, 6.5))
    reach = max(1.5 * tissue.entry_exit_distance, 10.0)
    _draw_tissue(ax, SimpleNamespace(tissue=tissue), reach)  # plot.py draws from plan.tissue
    ax.plot(planned[:, 0], planned[:, 1], color="k", lw=2.5, alpha=0.5, label="planned tip path")
    colors = plt.get_cmap("tab10")
    for i, trial in enumerate(trials):
        color = colors(i % 10)
        ax.plot(trial.points[:, 0], trial.points[:, 1], color=color, lw=1, label=trial.label)
        if trial.measurement is not None:
            ax.plot(*np.stack([trial.measurement.entry_point, trial.measurement.exit_point]).T,
                    "o", color=color, ms=5)
    ax.plot([], [], "o", color="grey", ms=5, label="measured entry/exit")
    points = np.vstack([planned, *(trial.points for trial in trials)])
    ax.set_xlim(-reach, reach)
    ax.set_ylim(min(points[:, 1].min(), 0.0) - 2.0, max(points[:, 1].max(), 0.0) + 2.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm), entry side positive")
    ax.set_ylabel("y (mm), out of the tissue")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("needle tip paths in the suture plane")
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path | str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
