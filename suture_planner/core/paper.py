"""The paper's acceptance case and published Table I: the one place these numbers live.

Aghajani Pedram et al., "Optimal Needle Diameter, Shape, and Path in Autonomous Suturing"
(SoCal Robotics Symposium 2017, arXiv 1901.04588), Table I and Section III:
gamma = 4 pi/5, l_io = 16 mm, w_w = 5.5 mm, all weights 1, Ethicon CTX needle, 8 trials on the
Raven II; l_ins = 10 mm and h_ti = 8 mm as the paper's runs used them (docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from suture_planner.core.model import PlanningConstraints, SutureParameters, TissueGeometry

PAPER_TISSUE = TissueGeometry(tissue_angle=4.0 * math.pi / 5.0, entry_exit_distance=16.0,
                              wound_width=5.5)
PAPER_CONSTRAINTS = PlanningConstraints(min_grasp_length=10.0, tissue_clearance=8.0)
PAPER_NEEDLE = "Ethicon CTX"


@dataclass(frozen=True)
class PaperTable:
    """The published Table I: desired, simulation, experiment mean ± std over ``trials``."""

    desired: SutureParameters
    simulation: SutureParameters
    experiment_mean: SutureParameters
    experiment_std: SutureParameters
    trials: int


PAPER_TABLE_I = PaperTable(
    desired=SutureParameters(beta_in=1.57, e_in=0.0, d_h=7.99, s_n=0.0, beta_out=1.57, e_out=0.0),
    simulation=SutureParameters(beta_in=1.91, e_in=4.56, d_h=9.15, s_n=0.0, beta_out=1.91,
                                e_out=4.56),
    experiment_mean=SutureParameters(beta_in=1.96, e_in=4.83, d_h=8.44, s_n=0.25, beta_out=2.03,
                                     e_out=4.69),
    experiment_std=SutureParameters(beta_in=0.07, e_in=0.62, d_h=0.73, s_n=0.12, beta_out=0.11,
                                    e_out=0.57),
    trials=8,
)
