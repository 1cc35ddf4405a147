"""ROS-free planner core: optimal needle diameter, shape and fixed-centre path for suturing.

Reproduces and extends Aghajani Pedram et al., "Optimal Needle Diameter, Shape, and Path in
Autonomous Suturing" (2017). Units: mm and rad. Entry point: :func:`plan`.
"""

from suture_planner.core.catalog import NeedleSpec, load_catalog
from suture_planner.core.errors import CatalogError, InvalidInputError, SuturePlannerError
from suture_planner.core.model import (
    CONSTRAINT_NAMES,
    PARAMETER_NAMES,
    PlanningConstraints,
    SearchDomain,
    SutureParameters,
    SutureWeights,
    TissueGeometry,
)
from suture_planner.core.optimizer import Alternative, Normalization, PlanResult, PlanStats, plan

__all__ = [
    "CONSTRAINT_NAMES",
    "PARAMETER_NAMES",
    "Alternative",
    "CatalogError",
    "InvalidInputError",
    "NeedleSpec",
    "Normalization",
    "PlanResult",
    "PlanStats",
    "PlanningConstraints",
    "SearchDomain",
    "SutureParameters",
    "SuturePlannerError",
    "SutureWeights",
    "TissueGeometry",
    "load_catalog",
    "plan",
]
