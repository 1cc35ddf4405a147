"""How sure a plan is: predicted spread of the suture parameters and probability of success.

Under an :class:`~suture_planner.core.error_model.ErrorModel`, every error source is drawn
(seeded, vectorised Monte Carlo) and carried through the needle-tissue model
(:func:`~suture_planner.core.model.evaluate`) on the *true* tissue:

* tissue: the plan was made on a measurement; the true tissue angle, entry-exit distance and
  wound width differ by the drawn errors, and the true wound frame is shifted and turned in the
  suture plane, which moves the plan's centre ``(s0, l0)`` seen from the true tissue;
* grasp: the needle sits ``ds`` further out of the jaw (the tip leads by ``ds``) and turned by
  ``dphi`` about the grasp point; the robot still turns the grasp about the planned centre, so
  the tip traces a circle about that centre with radius ``|tip' - C|``;
* robot: joint errors move the whole motion rigidly, linearised by
  :func:`~suture_planner.core.robot_error.robot_sensitivity` (centre shift and turn).

``s_n`` is predicted *signed*: the x of the needle's own centre (as the trials measure it,
+ toward the entry side), averaged over the passage through the tissue; with the needle turned
in the jaw it circles the tip circle's centre. Its mean and std are those of the signed offset,
whose magnitude is the model's ``s_n = |s0|``: for a plan on the symmetry line the folded
``|s0|`` has a mean of ``sqrt(2/pi)`` (0.80) and a std of ``sqrt(1 - 2/pi)`` (0.60) times the
signed offset's std, so its std would understate where the centre lands.

The tip's circle (centre, radius) and the needle's arc go into the model. The hand-off happens
at the planned rotation (docs/trajectory.md: the tip out by ``l_ins``), so the length outside
the tissue on the tail side at hand-off is ``r' (arc - theta') - tip out``, and
``grasp_switching`` holds when it is ``>= l_ins`` (nominally ``2 l_g - l_ins >= l_ins``, the
model's constraint). P(success) is the fraction of draws where every constraint holds.

A first-order estimate sits beside it: the same map, differentiated by central differences
in each standardised error, gives a std per output and ``Phi(margin / std)`` per constraint;
its P(success) is their product (exact for one active constraint).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from suture_planner.core.error_model import JOINT_COUNT, ErrorModel
from suture_planner.core.model import (
    CONSTRAINT_NAMES,
    PlanningConstraints,
    SutureParameters,
    TissueGeometry,
    evaluate,
)

DEFAULT_SAMPLES = 10_000
_HALF_PI = 0.5 * math.pi
#: Error sources in draw order; the robot's joints follow as ``JOINT_COUNT`` more columns.
SOURCES = ("tissue_angle", "entry_exit_distance", "wound_width", "wound_x", "wound_y",
           "wound_rotation", "grasp_position", "grasp_angle")
_FD_STEP = 1e-3  # central-difference step, in standard deviations


@dataclass(frozen=True)
class Stitch:
    """A planned stitch as the prediction needs it: tissue and limits (mm, rad), candidate
    centres, diameters and shapes (arrays of one shape, or floats), the driver's grasp arc
    from the tail (mm) and the robot's linear map ``(3, 7)``."""

    tissue: TissueGeometry
    constraints: PlanningConstraints
    s0: np.ndarray
    l0: np.ndarray
    d_c: np.ndarray
    a_n: np.ndarray
    robot_matrix: np.ndarray


@dataclass(frozen=True)
class FirstOrderEstimate:
    """Linearised spread: std of each parameter (``s_n``: of the signed ``s0``), probability of
    each constraint, and their product as P(success)."""

    std: SutureParameters
    constraint_probability: dict[str, float]
    success_probability: float


@dataclass(frozen=True)
class Prediction:
    """Monte Carlo prediction of one plan (mm, rad), with the first-order estimate beside it.

    ``mean``/``std``: of ``beta_in``, the distances ``e_in``, ``d_h``, ``e_out``, ``beta_out``
    and the *signed* centre offset ``s_n`` (x of the needle centre, + toward the entry side).
    ``entry_offsets``/``exit_offsets``: a few hundred drawn signed offsets along the surfaces
    (for the plot's band); ``handoff_length_*``: the tail-side length at hand-off.
    """

    mean: SutureParameters
    std: SutureParameters
    constraint_probability: dict[str, float]
    success_probability: float
    first_order: FirstOrderEstimate
    handoff_length_mean: float
    handoff_length_std: float
    samples: int
    seed: int
    entry_offsets: np.ndarray
    exit_offsets: np.ndarray
    note: str = ""

    def std_dict(self) -> dict[str, float]:
        return self.std.as_dict()


class _SampledTissue:
    """Tissue geometry holding arrays (the true tissue of every draw), as evaluate() reads it."""

    def __init__(self, gamma: np.ndarray, l_io: np.ndarray, w_w: np.ndarray,
                 desired_depth: float | None) -> None:
        self.tissue_angle = gamma
        self.entry_exit_distance = l_io
        self.wound_width = w_w
        self.phi = 0.5 * (math.pi - gamma)
        self.surface_length = (l_io - w_w) / (2.0 * np.cos(self.phi))
        self.edge_height = self.surface_length * np.sin(self.phi)
        self.depth_target = desired_depth if desired_depth else 0.5 * l_io


def standard_draws(samples: int, seed: int) -> np.ndarray:
    """Standard normal draws ``(samples, sources + joints)``: one seed, one result."""
    if samples < 2:
        raise ValueError(f"samples must be at least 2, got {samples}")
    return np.random.default_rng(seed).standard_normal((samples, len(SOURCES) + JOINT_COUNT))


def error_scales(model: ErrorModel) -> np.ndarray:
    """Std of every column of the draws (the joints: offset and noise combined)."""
    own = [model.tissue_angle_std, model.entry_exit_distance_std, model.wound_width_std,
           model.wound_position_std, model.wound_position_std, model.wound_rotation_std,
           model.grasp_position_std, model.grasp_angle_std]
    joints = np.hypot(model.joint_offset_std, model.joint_noise_std)
    return np.concatenate([own, joints])


@dataclass(frozen=True)
class Outcome:
    """Model outputs of every draw (arrays of the broadcast shape)."""

    parameters: np.ndarray | None  # (6, ...) in PARAMETER_NAMES order (e as distances, s_n
    # signed); None when not asked for (a screen)
    signed: np.ndarray | None  # (6, ...) the same with signed e offsets
    margins: dict[str, np.ndarray]
    handoff_length: np.ndarray
    deviations: np.ndarray  # (6, ...) |error| from the true tissue's ideal, for the cost


@dataclass(frozen=True)
class _Seat:
    """The needle as it sits in the jaw, in the planned needle frame (x_N to the planned tip,
    y_N along the travel): the tip's circle radius about the planned centre, how far the tip
    leads the plan (rad), the real needle frame's origin ``v`` and turn ``turn``."""

    radius: np.ndarray
    lead: np.ndarray
    v_x: np.ndarray
    v_y: np.ndarray
    turn: np.ndarray


def _seat(stitch: Stitch, slide: np.ndarray, angle: np.ndarray) -> _Seat:
    """Slide along the needle, then a turn about the grasp point, l_ins/2 from the tail."""
    r = 0.5 * stitch.d_c
    grasp_back = 2.0 * math.pi * stitch.a_n - 0.5 * stitch.constraints.min_grasp_length / r
    gx, gy = r * np.cos(-grasp_back), r * np.sin(-grasp_back)
    c, s = np.cos(angle), np.sin(angle)
    tip_x, tip_y = gx + c * (r - gx) + s * gy, gy + s * (r - gx) - c * gy
    return _Seat(np.hypot(tip_x, tip_y), np.arctan2(tip_y, tip_x) + slide / r,
                 gx - (c * gx - s * gy), gy - (s * gx + c * gy), angle + slide / r)


def _in_needle_frame(seat: _Seat, center: tuple, omega_x: np.ndarray, point: tuple
                     ) -> np.ndarray:
    """Angle (rad, + toward the tip's travel) of a plane point about the real needle frame,
    when the planned needle frame's x axis points at ``omega_x`` (from straight down)."""
    dx, dy = point[0] - center[0], point[1] - center[1]
    a = dx * np.sin(omega_x) - dy * np.cos(omega_x) - seat.v_x
    b = -dx * np.cos(omega_x) - dy * np.sin(omega_x) - seat.v_y
    c, s = np.cos(seat.turn), np.sin(seat.turn)
    return np.arctan2(-s * a + c * b, c * a + s * b)


def outcome(stitch: Stitch, errors: np.ndarray, parameters: bool = True) -> Outcome:
    """Carry errors ``(..., sources + joints)`` (model units) through the model; without
    ``parameters`` only the margins, hand-off length and deviations (what a screen needs)."""
    e = np.moveaxis(np.asarray(errors, dtype=float), -1, 0)
    tissue, limits = stitch.tissue, stitch.constraints
    true = _SampledTissue(np.minimum(tissue.tissue_angle + e[0], math.pi),
                          tissue.entry_exit_distance + e[1], tissue.wound_width + e[2],
                          tissue.desired_depth)
    robot = np.tensordot(stitch.robot_matrix, e[len(SOURCES):], axes=1)  # (3, ...)
    seat = _seat(stitch, e[6], e[7])
    # Centre seen from the true wound frame (turned by e[5], shifted by e[3], e[4]); angles
    # seen from it turn by robot[2] - e[5].
    cx, cy = stitch.s0 + robot[0] - e[3], stitch.l0 + robot[1] - e[4]
    cos_w, sin_w = np.cos(e[5]), np.sin(e[5])
    s0, l0 = cos_w * cx + sin_w * cy, -sin_w * cx + cos_w * cy
    turn = robot[2] - e[5]
    ev = evaluate(true, limits, s0, l0, 2.0 * seat.radius, stitch.a_n)
    plan = evaluate(tissue, limits, stitch.s0, stitch.l0, stitch.d_c, stitch.a_n)
    omega_in_plan = _HALF_PI - tissue.phi - (plan.beta_in - _HALF_PI)
    entry_offset, beta_in = _entry(true, ev, s0, l0, seat, omega_in_plan + turn - seat.lead)
    entry = (0.5 * true.entry_exit_distance - entry_offset * np.cos(true.phi),
             entry_offset * np.sin(true.phi))
    # Hand-off at the planned rotation, the planned tip l_ins past the planned exit: the
    # needle outside the tissue behind the entry point, measured along the needle.
    omega_out_plan = (plan.beta_out - _HALF_PI) - (_HALF_PI - tissue.phi)
    r = 0.5 * stitch.d_c
    omega_handoff = omega_out_plan - limits.min_grasp_length / r + turn
    handoff = r * (2.0 * math.pi * stitch.a_n
                   + _in_needle_frame(seat, (s0, l0), omega_handoff, entry))
    margins = dict(ev.margins)
    margins["entry_on_tissue"] = true.surface_length - entry_offset
    margins["grasp_switching"] = handoff - limits.min_grasp_length
    deviations = ev.deviations(true)
    deviations[0], deviations[1] = np.abs(beta_in - _HALF_PI), np.abs(entry_offset)
    if not parameters:
        return Outcome(None, None, margins, handoff, deviations)
    center_x = _needle_center_x(true, ev, s0, seat, beta_in)
    signed = np.stack([beta_in, entry_offset, ev.d_h, center_x + 0.0 * ev.d_h,
                       ev.beta_out, ev.exit_offset])
    values = signed.copy()
    values[[1, 5]] = np.abs(values[[1, 5]])
    return Outcome(values, signed, margins, handoff, deviations)


def _entry(true: _SampledTissue, ev, s0, l0, seat: _Seat, omega_tip: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Entry offset and angle. A tip leading the plan is in the tissue already at the bite
    pose: it went in during the approach, straight down, where it stands (the trajectory lowers
    the needle along z_W); otherwise it enters where its circle crosses the surface."""
    half, c, s = 0.5 * true.entry_exit_distance, np.cos(true.phi), np.sin(true.phi)
    tip_x = s0 + seat.radius * np.sin(omega_tip)
    tip_y = l0 - seat.radius * np.cos(omega_tip)
    early = (tip_x - half) * s + tip_y * c < 0.0
    offset = np.where(early, -(tip_x - half) / c, ev.entry_offset)
    point_x, point_y = half - offset * c, offset * s
    omega = np.arctan2(point_x - s0, l0 - point_y)  # of the entry point, from straight down
    return offset, np.where(early, math.pi - true.phi - omega, ev.beta_in)


def _needle_center_x(true: _SampledTissue, ev, s0, seat: _Seat, beta_in) -> np.ndarray:
    """x of the needle's own centre averaged over the passage through the tissue (what the
    trials measure as s_n): turned in the jaw, it is off the tip circle's centre by ``v``,
    which turns with the needle."""
    omega_in = math.pi - true.phi - beta_in + seat.lead
    omega_out = (ev.beta_out - _HALF_PI) - (_HALF_PI - true.phi) + seat.lead
    span = np.where(np.abs(omega_in - omega_out) > 1e-9, omega_in - omega_out, 1e-9)
    mean_sin = (np.cos(omega_out) - np.cos(omega_in)) / span
    mean_cos = (np.sin(omega_in) - np.sin(omega_out)) / span
    return s0 + seat.v_x * mean_sin - seat.v_y * mean_cos


def _success(margins: dict[str, np.ndarray]) -> np.ndarray:
    ok = np.ones(np.shape(margins[CONSTRAINT_NAMES[0]]), dtype=bool)
    for name in CONSTRAINT_NAMES:
        ok &= margins[name] >= 0.0
    return ok


def first_order(stitch: Stitch, model: ErrorModel) -> FirstOrderEstimate:
    """Linearised std and constraint probabilities of one stitch (scalars in ``stitch``)."""
    scales = error_scales(model)
    k = len(scales)
    steps = np.vstack([np.zeros(k), np.diag(_FD_STEP * scales), -np.diag(_FD_STEP * scales)])
    out = outcome(stitch, steps)
    outputs = np.vstack([out.signed, [out.margins[name] for name in CONSTRAINT_NAMES]])
    used = scales > 0.0
    slope = np.zeros((outputs.shape[0], k))
    slope[:, used] = (outputs[:, 1:k + 1] - outputs[:, k + 1:])[:, used] / (2.0 * _FD_STEP)
    std = np.sqrt(np.sum(slope * slope, axis=1))  # per standard deviation of each source
    nominal = outputs[:, 0]
    probability = {}
    for i, name in enumerate(CONSTRAINT_NAMES):
        margin, spread = nominal[6 + i], std[6 + i]
        if not np.isfinite(margin):
            probability[name] = 0.0
        elif spread == 0.0 or not np.isfinite(spread):
            probability[name] = float(margin >= 0.0)
        else:
            probability[name] = float(ndtr(margin / spread))
    return FirstOrderEstimate(SutureParameters(*(float(v) for v in std[:6])), probability,
                              float(np.prod(list(probability.values()))))


def predict_stitch(stitch: Stitch, model: ErrorModel, samples: int = DEFAULT_SAMPLES,
                   seed: int = 0, note: str = "") -> Prediction:
    """Monte Carlo prediction of one stitch (scalars in ``stitch``), first order beside it."""
    return predict_with_outcome(stitch, model, samples, seed, note)[0]


def predict_with_outcome(stitch: Stitch, model: ErrorModel, samples: int = DEFAULT_SAMPLES,
                         seed: int = 0, note: str = "") -> tuple[Prediction, Outcome]:
    """:func:`predict_stitch` with the draws' outcome, for callers that need more of it."""
    draws = standard_draws(samples, seed) * error_scales(model)
    out = outcome(stitch, draws)
    ok = _success(out.margins)
    with warnings.catch_warnings():  # a draw whose circle misses the tissue is NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(out.parameters, axis=1)
        std = np.nanstd(out.parameters, axis=1)
        handoff_mean = float(np.nanmean(out.handoff_length))
        handoff_std = float(np.nanstd(out.handoff_length))
    probability = {name: float(np.mean(out.margins[name] >= 0.0)) for name in CONSTRAINT_NAMES}
    shown = slice(0, min(samples, 400))
    return Prediction(
        mean=SutureParameters(*(float(v) for v in mean)),
        std=SutureParameters(*(float(v) for v in std)),
        constraint_probability=probability, success_probability=float(np.mean(ok)),
        first_order=first_order(stitch, model), handoff_length_mean=handoff_mean,
        handoff_length_std=handoff_std, samples=samples, seed=seed,
        entry_offsets=out.signed[1, shown].copy(), exit_offsets=out.signed[5, shown].copy(),
        note=note), out


def stitch_of(plan, model: ErrorModel, arm: str = "right") -> tuple[Stitch, str]:
    """The stitch of a feasible plan, with the robot linearised when the model has joint errors;
    returns it with a note on the robot part."""
    from suture_planner.core.robot_error import robot_sensitivity

    if any(model.joint_offset_std) or any(model.joint_noise_std):
        sensitivity = robot_sensitivity(plan, arm)
        matrix, note = sensitivity.matrix, sensitivity.note
    else:
        matrix, note = np.zeros((3, JOINT_COUNT)), "no robot errors in the model"
    needle = plan.needle
    return Stitch(plan.tissue, plan.constraints, float(plan.center_mm[0]),
                  float(plan.center_mm[1]), float(needle.diameter_mm), float(needle.shape),
                  matrix), note


def predict(plan, model: ErrorModel | None = None, samples: int = DEFAULT_SAMPLES,
            seed: int = 0) -> Prediction:
    """Prediction of a feasible plan (a :class:`~suture_planner.core.optimizer.PlanResult`)
    under ``model`` (default: :class:`ErrorModel`'s defaults)."""
    model = ErrorModel() if model is None else model
    if not plan.feasible or plan.needle is None:
        raise ValueError("an infeasible plan has nothing to predict")
    stitch, note = stitch_of(plan, model)
    return predict_stitch(stitch, model, samples, seed, note)

