"""Needle–tissue kinematics in the suture plane: inputs, six suture parameters, constraints.

The model is the one docs/model.md states (our reconstruction of Aghajani Pedram et al.,
ICRA 2017). Units: mm and rad. Axes: x across the wound, positive on the entry side; y up.

Everything here is vectorised: :func:`evaluate` takes arrays of candidates
``(s0, l0, d_c, a_n)`` (broadcastable) and returns arrays.

Formula choices (checked against the paper's Table I, see docs/planner.md):

* Entry/exit errors: the paper defines ``e_in``/``e_out`` as the *distance* between actual and
  desired points; :class:`SutureParameters` reports that distance (>= 0). The signed offset
  along the surface (positive toward the wound) is kept in :attr:`Evaluation.entry_offset`.
* The needle tip enters at the circle's crossing of the entry surface farther from the wound and
  turns about C (clockwise in this frame) under the wound to the exit side.
* The reference page's "d_h > 0" and "chord Ia-Oa >= w_w" conditions are implied by the
  ``*_on_tissue`` constraints (Ia, Oa lie at or below the edge height, outside the wound), so
  they are not separate constraints. That the arc from Ia to Oa then stays inside the tissue
  (no second crossing of a surface) is checked by a property test, not by a constraint.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from functools import cached_property, lru_cache
from typing import NamedTuple

import numpy as np

from suture_planner.core import validation
from suture_planner.core.errors import InvalidInputError

#: Needle shapes of the continuous search (fraction of a full circle).
STANDARD_SHAPES: tuple[float, ...] = (0.25, 0.375, 0.5, 0.625)

#: Names of the six suture parameters, in cost order.
PARAMETER_NAMES: tuple[str, ...] = ("beta_in", "e_in", "d_h", "s_n", "beta_out", "e_out")
PARAMETER_UNITS: dict[str, str] = {"beta_in": "rad", "e_in": "mm", "d_h": "mm", "s_n": "mm",
                                   "beta_out": "rad", "e_out": "mm"}

#: Named kinematic constraints; a candidate is feasible when every margin is >= 0 (margins in
#: mm, except ``passes_under_wound`` in rad).
CONSTRAINT_NAMES: tuple[str, ...] = (
    "entry_reach",  # the needle circle meets the entry-side surface line
    "exit_reach",  # ... and the exit-side surface line
    "entry_on_tissue",  # actual entry point on the tissue, not in the wound
    "exit_on_tissue",  # actual exit point on the tissue, not in the wound
    "passes_under_wound",  # the arc inside the tissue has positive central angle
    "grasp_switching",  # needle length outside the tissue on each side >= l_ins
    "bite_clearance",  # at bite, the needle tail stands >= h_ti above the wound edges
    "extraction_clearance",  # at extraction, the needle tip stands >= h_ti above them
)

#: Constraint each constraint turns into when the tissue is mirrored (s0 -> -s0).
MIRRORED_CONSTRAINT: dict[str, str] = {
    "entry_reach": "exit_reach",
    "exit_reach": "entry_reach",
    "entry_on_tissue": "exit_on_tissue",
    "exit_on_tissue": "entry_on_tissue",
    "passes_under_wound": "passes_under_wound",
    "grasp_switching": "grasp_switching",
    "bite_clearance": "extraction_clearance",
    "extraction_clearance": "bite_clearance",
}

_HALF_PI = 0.5 * math.pi
#: Largest accepted weight. Weights are relative (only their ratios matter), and a bound keeps
#: every cost finite and far from floating-point overflow.
MAX_WEIGHT = 1e6


def _finite(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise :class:`InvalidInputError` naming it."""
    return validation.finite(name, value)


def _positive(name: str, value: object, unit: str = "mm") -> float:
    return validation.positive(name, value, unit)


def _non_negative(name: str, value: object, unit: str = "mm") -> float:
    return validation.non_negative(name, value, unit)


@dataclass(frozen=True)
class TissueGeometry:
    """Symmetric wound geometry in the suture plane (rad, mm); validated on construction.

    ``desired_depth`` of ``None`` or 0 means the paper's default ``l_io / 2``.
    """

    tissue_angle: float
    entry_exit_distance: float
    wound_width: float
    desired_depth: float | None = None

    def __post_init__(self) -> None:
        gamma = _finite("tissue_angle", self.tissue_angle)
        if not 0.0 < gamma <= math.pi:
            raise InvalidInputError("tissue_angle", f"must be in (0, pi] rad, got {gamma!r}")
        l_io = _positive("entry_exit_distance", self.entry_exit_distance)
        w_w = _positive("wound_width", self.wound_width)
        if w_w >= l_io:
            raise InvalidInputError(
                "wound_width",
                f"must be smaller than entry_exit_distance ({l_io!r} mm), got {w_w!r} mm",
            )
        depth = self.desired_depth
        if depth is not None:
            depth = _non_negative("desired_depth", depth)
        object.__setattr__(self, "tissue_angle", gamma)
        object.__setattr__(self, "entry_exit_distance", l_io)
        object.__setattr__(self, "wound_width", w_w)
        object.__setattr__(self, "desired_depth", depth)

    # The geometry below is written with numpy functions so that a sweep of tissues holding
    # arrays (core/selection_map.py) reuses these very properties. The model reads them in
    # its inner loops, so each is computed once per (immutable) tissue.

    @cached_property
    def phi(self) -> float:
        """Inclination of each surface, rising toward the wound: ``(pi - gamma) / 2``."""
        return 0.5 * (math.pi - self.tissue_angle)

    @cached_property
    def surface_length(self) -> float:
        """Length ``t`` of each tissue surface from the desired point to the wound edge."""
        return (self.entry_exit_distance - self.wound_width) / (2.0 * np.cos(self.phi))

    @cached_property
    def edge_height(self) -> float:
        """Height ``h_e`` of the wound edges above the desired entry/exit points."""
        return self.surface_length * np.sin(self.phi)

    @property
    def depth_target(self) -> float:
        """Ideal needle depth below the wound edges (``l_io / 2`` unless the surgeon asks)."""
        if not self.desired_depth:
            return 0.5 * self.entry_exit_distance
        return self.desired_depth

    def surfaces(self) -> tuple[SurfaceLine, SurfaceLine]:
        """The entry-side and exit-side tissue surfaces, each from its desired point to its
        wound edge: the one description of the tissue that the model's users draw and
        measure against."""
        half = 0.5 * self.entry_exit_distance
        c, s = math.cos(self.phi), math.sin(self.phi)
        t = self.surface_length
        return (SurfaceLine(np.array([half, 0.0]), np.array([s, c]), np.array([-c, s]), t),
                SurfaceLine(np.array([-half, 0.0]), np.array([-s, c]), np.array([c, s]), t))

    def desired_points(self) -> np.ndarray:
        """Desired entry ``Id`` and exit ``Od`` points, shape (2, 2)."""
        half = 0.5 * self.entry_exit_distance
        return np.array([[half, 0.0], [-half, 0.0]])

    def edges(self) -> np.ndarray:
        """Entry-side and exit-side wound edges ``(+-w_w/2, h_e)``, shape (2, 2)."""
        half_width = 0.5 * self.wound_width
        return np.array([[half_width, self.edge_height], [-half_width, self.edge_height]])


@dataclass(frozen=True)
class SurfaceLine:
    """One tissue surface in the suture plane (mm): from its desired point ``desired``, along
    the unit vector ``toward_wound``, to its wound edge ``length`` away; ``normal`` is the unit
    normal pointing out of the tissue (air side)."""

    desired: np.ndarray
    normal: np.ndarray
    toward_wound: np.ndarray
    length: float

    @property
    def edge(self) -> np.ndarray:
        """The wound edge at the surface's upper end."""
        return self.desired + self.length * self.toward_wound

    def side(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of points (..., 2) to the line, + on the air side."""
        return (np.asarray(points) - self.desired) @ self.normal

    def offset(self, points: np.ndarray) -> np.ndarray:
        """Signed offset of points along the surface from the desired point, + toward the
        wound."""
        return (np.asarray(points) - self.desired) @ self.toward_wound

    def polyline(self, overhang: float) -> np.ndarray:
        """Points (3, 2) of the surface drawn from ``overhang`` mm beyond the desired point
        (away from the wound) up to the wound edge."""
        return np.stack([self.desired - overhang * self.toward_wound, self.desired, self.edge])


@dataclass(frozen=True)
class SutureWeights:
    """Weights ``lambda_i`` of the six normalised errors: relative, each in ``[0, 1e6]``
    (:data:`MAX_WEIGHT`), not all zero; a larger value is refused, naming the field."""

    entry_angle: float = 1.0
    entry_error: float = 1.0
    depth: float = 1.0
    symmetry: float = 1.0
    exit_angle: float = 1.0
    exit_error: float = 1.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            weight = _non_negative(name, getattr(self, name), "")
            if weight > MAX_WEIGHT:
                raise InvalidInputError(name, f"must be <= {MAX_WEIGHT:g} (weights are "
                                              f"relative: scale them down), got {weight!r}")
            object.__setattr__(self, name, weight)
        if not any(getattr(self, name) > 0.0 for name in self.__dataclass_fields__):
            raise InvalidInputError("weights", "at least one weight must be > 0, all are 0")

    def as_array(self) -> np.ndarray:
        """Weights in :data:`PARAMETER_NAMES` order."""
        return np.array(
            [self.entry_angle, self.entry_error, self.depth, self.symmetry, self.exit_angle,
             self.exit_error]
        )

    def mirrored(self) -> SutureWeights:
        """Weights of the mirrored problem (entry and exit swap roles)."""
        return SutureWeights(self.exit_angle, self.exit_error, self.depth, self.symmetry,
                             self.entry_angle, self.entry_error)


@dataclass(frozen=True)
class PlanningConstraints:
    """Instrument limits: shortest graspable length ``l_ins`` and clearance ``h_ti`` (mm)."""

    min_grasp_length: float = 10.0
    tissue_clearance: float = 8.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "min_grasp_length",
                           _non_negative("min_grasp_length", self.min_grasp_length))
        object.__setattr__(self, "tissue_clearance",
                           _non_negative("tissue_clearance", self.tissue_clearance))


@dataclass(frozen=True)
class SearchDomain:
    """Continuous search domain: needle diameters (mm) and shapes; positions follow the tissue.

    ``s0`` spans ``[-l_io/2, l_io/2]`` and ``l0`` spans ``[-l_io, 2 l_io]`` (reference page).
    """

    diameter_min: float = 10.0
    diameter_max: float = 77.0
    shapes: tuple[float, ...] = STANDARD_SHAPES

    def __post_init__(self) -> None:
        d_min = _positive("diameter_min", self.diameter_min)
        d_max = _positive("diameter_max", self.diameter_max)
        if d_max <= d_min:
            raise InvalidInputError("diameter_max",
                                    f"must exceed diameter_min ({d_min!r} mm), got {d_max!r}")
        shapes = tuple(sorted(_validate_shape("shapes", a) for a in self.shapes))
        if not shapes:
            raise InvalidInputError("shapes", "at least one needle shape is needed")
        object.__setattr__(self, "diameter_min", d_min)
        object.__setattr__(self, "diameter_max", d_max)
        object.__setattr__(self, "shapes", shapes)

    def bounds(self, tissue: TissueGeometry) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of ``(s0, l0, d_c)`` for ``tissue``."""
        l_io = tissue.entry_exit_distance
        return (np.array([-0.5 * l_io, -l_io, self.diameter_min]),
                np.array([0.5 * l_io, 2.0 * l_io, self.diameter_max]))


def _validate_shape(name: str, value: object) -> float:
    shape = _finite(name, value)
    if not 0.0 < shape < 1.0:
        raise InvalidInputError(name, f"needle shape must be a fraction in (0, 1), got {shape!r}")
    return shape


@dataclass(frozen=True)
class SutureParameters:
    """The six suture parameters (rad, mm); ``e_in``/``e_out`` are distances (>= 0)."""

    beta_in: float
    e_in: float
    d_h: float
    s_n: float
    beta_out: float
    e_out: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def ideal(cls, tissue: TissueGeometry) -> SutureParameters:
        """Ideal values from the suturing guidelines (right angles, zero errors, target depth)."""
        return cls(_HALF_PI, 0.0, tissue.depth_target, 0.0, _HALF_PI, 0.0)


@dataclass(frozen=True)
class Evaluation:
    """Model outputs for an array of candidates (all arrays share one broadcast shape)."""

    beta_in: np.ndarray
    entry_offset: np.ndarray  # signed, along the entry surface from Id, + toward the wound
    d_h: np.ndarray
    s_n: np.ndarray
    beta_out: np.ndarray
    exit_offset: np.ndarray
    grasp_length: np.ndarray
    margins: dict[str, np.ndarray] = field(repr=False)

    @property
    def feasible(self) -> np.ndarray:
        """True where every constraint margin is >= 0 (NaN margins are violations)."""
        result = np.ones(np.shape(self.beta_in), dtype=bool)
        for margin in self.margins.values():
            result &= margin >= 0.0
        return result

    def deviations(self, tissue: TissueGeometry) -> np.ndarray:
        """Absolute errors ``Delta_i`` from the ideal, shape ``(6, *shape)``."""
        return np.stack([
            np.abs(self.beta_in - _HALF_PI),
            np.abs(self.entry_offset),
            np.abs(self.d_h - tissue.depth_target),
            self.s_n,
            np.abs(self.beta_out - _HALF_PI),
            np.abs(self.exit_offset),
        ])


def evaluate(
    tissue: TissueGeometry,
    constraints: PlanningConstraints,
    s0: np.ndarray | float,
    l0: np.ndarray | float,
    d_c: np.ndarray | float,
    a_n: np.ndarray | float,
) -> Evaluation:
    """Suture parameters and constraint margins of needle candidates ``(s0, l0, d_c, a_n)``.

    Inputs broadcast against each other; intermediate values keep the smallest shape they
    need (the angles do not depend on ``a_n``), so a grid passed as orthogonal axes is cheap.
    Candidates whose circle misses a surface get NaN parameters and NaN margins (a NaN
    margin counts as violated: feasibility tests ``margin >= 0``). ``tissue`` may also be an
    object with the same attributes holding arrays that broadcast to the candidates' shape
    (sampled tissues of the uncertainty prediction).
    """
    s0, l0, d_c, a_n = (np.asarray(v, dtype=float) for v in (s0, l0, d_c, a_n))
    shape = np.broadcast_shapes(s0.shape, l0.shape, d_c.shape, a_n.shape)
    r = 0.5 * d_c
    side_in = _side(tissue, l0, 0.5 * tissue.entry_exit_distance - s0, r)
    side_out = _side(tissue, l0, 0.5 * tissue.entry_exit_distance + s0, r)
    theta = tissue.tissue_angle - side_in.alpha - side_out.alpha  # central angle in tissue
    arc = 2.0 * math.pi * a_n  # needle arc angle
    grasp_length = 0.5 * r * (arc - theta)

    tail_at_bite, tip_at_extraction = _end_heights(tissue, l0, arc, side_in, side_out)
    clearance = tissue.edge_height + constraints.tissue_clearance
    t = tissue.surface_length

    margins = {
        name: _full(value, shape) for name, value in (
            ("entry_reach", side_in.reach),
            ("exit_reach", side_out.reach),
            ("entry_on_tissue", t - side_in.offset),
            ("exit_on_tissue", t - side_out.offset),
            ("passes_under_wound", theta),
            ("grasp_switching", grasp_length - constraints.min_grasp_length),
            ("bite_clearance", tail_at_bite - clearance),
            ("extraction_clearance", tip_at_extraction - clearance),
        )
    }
    return Evaluation(
        beta_in=_full(_HALF_PI + side_in.alpha, shape),
        entry_offset=_full(side_in.offset, shape),
        d_h=_full(tissue.edge_height - (l0 - r), shape),
        s_n=_full(np.abs(s0), shape),
        beta_out=_full(_HALF_PI + side_out.alpha, shape),
        exit_offset=_full(side_out.offset, shape),
        grasp_length=_full(grasp_length, shape),
        margins=margins,
    )


def _end_heights(tissue: TissueGeometry, l0: np.ndarray, arc: np.ndarray, side_in: _Side,
                 side_out: _Side) -> tuple[np.ndarray, np.ndarray]:
    """Height of the tail at bite and of the tip at extraction (mm, y up).

    The tail at bite stands at l0 - r cos(omega_in + arc), with omega_in = pi/2 - phi - alpha_in
    the angle of Ia from straight down; expanded so no further trigonometry of the full grid is
    needed. The tip at extraction is the mirror image.
    """
    lead = _HALF_PI - tissue.phi + arc
    cos_lead, sin_lead = np.cos(lead), np.sin(lead)
    return (l0 - sin_lead * side_in.delta - cos_lead * side_in.half_chord,
            l0 - sin_lead * side_out.delta - cos_lead * side_out.half_chord)


@dataclass(frozen=True)
class _Side:
    """Where the needle circle meets one tissue surface line (arrays, broadcast shapes)."""

    delta: np.ndarray  # signed distance from C to the line, + on the air side
    reach: np.ndarray  # r - |delta|: >= 0 when the circle meets the line
    alpha: np.ndarray  # asin(delta / r); NaN where the circle misses the line
    half_chord: np.ndarray  # r cos(alpha)
    offset: np.ndarray  # signed offset of the crossing from the desired point, + to the wound


def _side(tissue: TissueGeometry, l0: np.ndarray, run: np.ndarray, r: np.ndarray) -> _Side:
    """The circle of radius ``r`` about ``C`` against the surface whose desired point lies
    ``run`` along x from C's foot (``l_io/2 - s0`` on the entry side, ``l_io/2 + s0`` exit)."""
    # numpy, not math: a sampled tissue (the uncertainty prediction) holds arrays
    sin_phi, cos_phi = np.sin(tissue.phi), np.cos(tissue.phi)
    delta = l0 * cos_phi - run * sin_phi
    with np.errstate(invalid="ignore"):
        alpha = np.arcsin(delta / r)
        half_chord = np.sqrt(r * r - delta * delta)
    offset = run * cos_phi + l0 * sin_phi - half_chord
    return _Side(delta, r - np.abs(delta), alpha, half_chord, offset)


class _BothSides(NamedTuple):
    """Entry (index 0) and exit (index 1) side of candidates along a leading axis of 2 (a
    tuple: the search kernel makes one per call)."""

    r: np.ndarray
    arc: np.ndarray  # needle arc angle
    delta: np.ndarray
    alpha: np.ndarray
    offset: np.ndarray
    end_height: np.ndarray  # tail at bite (entry side), tip at extraction (exit side)
    theta: np.ndarray  # central angle in tissue


def _both_sides(tissue: TissueGeometry, k: _KernelConstants, s0, l0, d_c, a_n,
                clip: bool) -> _BothSides:
    """:func:`evaluate`'s side formulas for both sides at once. With ``clip`` the asin ratio
    is clipped to [-1, 1]: unchanged where the circle meets the surface, and it avoids
    numpy's slow NaN path elsewhere (only for callers that test reach themselves)."""
    ndim = max(np.ndim(s0), np.ndim(l0), np.ndim(d_c), np.ndim(a_n))
    r = 0.5 * np.asarray(d_c, dtype=float)
    sides = _SIDE_SIGNS.reshape((2,) + (1,) * ndim)
    run = k.half + sides * s0  # along x from C's foot to Id (entry side), Od (exit side)
    delta = l0 * k.cos_phi - run * k.sin_phi
    with np.errstate(invalid="ignore"):
        ratio = delta / r
        alpha = np.arcsin(np.minimum(np.maximum(ratio, -1.0), 1.0) if clip else ratio)
        half_chord = np.sqrt(r * r - delta * delta)
    offset = run * k.cos_phi + l0 * k.sin_phi - half_chord
    arc = 2.0 * math.pi * a_n
    lead = k.lead + arc
    end_height = l0 - np.sin(lead) * delta - np.cos(lead) * half_chord
    theta = tissue.tissue_angle - alpha[0] - alpha[1]
    return _BothSides(r, arc, delta, alpha, offset, end_height, theta)


def deviations_and_feasibility(
    tissue: TissueGeometry,
    constraints: PlanningConstraints,
    s0: np.ndarray | float,
    l0: np.ndarray | float,
    d_c: np.ndarray | float,
    a_n: np.ndarray | float,
) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """The six absolute errors ``Delta_i`` and the feasibility of candidates, with as few
    array operations as possible (the optimiser's inner loop).

    Same formulas as :func:`evaluate`, with the entry and exit sides computed together along
    a leading axis of length 2. Each ``margin >= 0`` test is written as the equivalent
    comparison of its two terms, so feasibility agrees bit for bit; the errors agree to
    rounding. Inputs broadcast; ``tissue`` may hold arrays (a sweep), no more dimensions
    than the candidates, if it hashes by identity (the constants are cached per tissue).
    """
    k = _kernel_constants(tissue, constraints)
    both = _both_sides(tissue, k, s0, l0, d_c, a_n, clip=True)
    r, offset, alpha = both.r, both.offset, both.alpha
    sides_ok = ((np.abs(both.delta) <= r) & (offset <= k.surface_length)
                & (both.end_height >= k.clearance))
    feasible = (sides_ok[0] & sides_ok[1] & (both.theta >= 0.0)
                & (0.5 * r * (both.arc - both.theta) >= constraints.min_grasp_length))
    angle_error, point_error = np.abs(alpha), np.abs(offset)
    deviations = (angle_error[0], point_error[0], np.abs(r - l0 + k.depth_offset),
                  np.abs(s0), angle_error[1], point_error[1])
    return deviations, feasible


def constraint_violations(
    tissue: TissueGeometry,
    constraints: PlanningConstraints,
    s0: np.ndarray | float,
    l0: np.ndarray | float,
    d_c: np.ndarray | float,
    a_n: np.ndarray | float,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Where each margin of :func:`evaluate` is below zero, and where all are >= 0, bit for
    bit, without the suture parameters (the segments of
    :func:`~suture_planner.core.boundaries.line_segments`). As there, a NaN margin (the
    circle misses a surface) is not a violation of that constraint but is infeasible."""
    k = _kernel_constants(tissue, constraints)
    both = _both_sides(tissue, k, s0, l0, d_c, a_n, clip=False)
    shape = np.broadcast_shapes(*(np.shape(v) for v in (s0, l0, d_c, a_n)))
    reach_ok = np.abs(both.delta) <= both.r
    off = both.offset > k.surface_length
    low_end = both.end_height < k.clearance
    grasp = 0.5 * both.r * (both.arc - both.theta)
    violated = {name: _full(value, shape) for name, value in (
        ("entry_reach", ~reach_ok[0]), ("exit_reach", ~reach_ok[1]),
        ("entry_on_tissue", off[0]), ("exit_on_tissue", off[1]),
        ("passes_under_wound", both.theta < 0.0),
        ("grasp_switching", grasp < constraints.min_grasp_length),
        ("bite_clearance", low_end[0]), ("extraction_clearance", low_end[1]),
    )}
    feasible = (reach_ok[0] & reach_ok[1] & (both.offset <= k.surface_length).all(axis=0)
                & (both.end_height >= k.clearance).all(axis=0) & (both.theta >= 0.0)
                & (grasp >= constraints.min_grasp_length))
    return violated, _full(feasible, shape)


def _full(value: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` broadcast to ``shape`` (itself when it has that shape: broadcasting costs
    a few microseconds a call even when there is nothing to do)."""
    return value if value.shape == shape else np.broadcast_to(value, shape)


#: Candidates per call when every segment of hundreds of lines is classified
#: (:func:`~suture_planner.core.boundaries.line_segments`): one call's temporaries would be
#: big enough for the allocator to hand their memory back to the system, and faulting it in
#: again costs more than a few calls.
CANDIDATES_PER_CALL = 4096

_SIDE_SIGNS = np.array([-1.0, 1.0])  # entry side: half - s0; exit side: half + s0


@dataclass(frozen=True)
class _KernelConstants:
    half: float
    sin_phi: float
    cos_phi: float
    surface_length: float
    clearance: float  # edge height + tissue clearance
    depth_offset: float  # edge height - depth target, so d_h - target = r - l0 + this
    lead: float  # pi/2 - phi; plus the arc angle it gives the needle end's direction


@lru_cache(maxsize=16)
def _kernel_constants(tissue: TissueGeometry,
                      constraints: PlanningConstraints) -> _KernelConstants:
    phi = tissue.phi
    return _KernelConstants(
        half=0.5 * tissue.entry_exit_distance, sin_phi=np.sin(phi), cos_phi=np.cos(phi),
        surface_length=tissue.surface_length,
        clearance=tissue.edge_height + constraints.tissue_clearance,
        depth_offset=tissue.edge_height - tissue.depth_target, lead=_HALF_PI - phi)


def entry_exit_points(tissue: TissueGeometry, entry_offset: float,
                      exit_offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Actual entry and exit points ``(x, y)`` from the signed offsets along the surfaces."""
    half = 0.5 * tissue.entry_exit_distance
    cos_phi, sin_phi = math.cos(tissue.phi), math.sin(tissue.phi)
    entry = np.array([half - entry_offset * cos_phi, entry_offset * sin_phi])
    exit_ = np.array([-half + exit_offset * cos_phi, exit_offset * sin_phi])
    return entry, exit_
