"""How sure a whole wound plan is: per-stitch and joint P(success), spread and spacing (no ROS).

Every stitch of a :class:`~suture_planner.core.wound_planner.WoundPlan` is predicted as a single
stitch is (:mod:`suture_planner.core.prediction`), with two differences:

* the robot part is linearised at the stitch's own driving arm and joints (half-way through
  its drive, from the wound planner's IK; :func:`~suture_planner.core.robot_error.
  stitch_sensitivity`), not once at the default work cell with the right arm;
* the stitches are drawn *jointly*, with the errors a closure shares drawn once:

  - the tissue measurement (tissue angle, entry-exit distance, wound width, the wound frame's
    shift and turn): the wound is measured once, so all stitches see the same error;
  - each arm's constant joint offsets: shared by every stitch that arm drives;
  - per stitch: the needle's seat in the jaw (it is grasped again for every stitch) and the
    joints' sensor noise.

P(every stitch succeeds) is the fraction of joint draws in which every stitch meets every
constraint; it is not the product of the stitches' probabilities where errors are shared. The
spacing error between neighbouring stitches is the difference of their bites' shifts along the
wound line (the robot's along-line map applied to each stitch's joint errors): an offset shared
by two stitches of the same arm at nearby poses mostly cancels, one of two different arms
does not. The sensor noise is white from sample to sample, and a measured bite averages it
over its two crossings: it enters the bite at a third of its variance
(:data:`BITE_NOISE_SCALE`), while the constraints see it held over the stitch. A wound
estimated from a point cloud passes its estimate's std with :class:`TissueUncertainty`,
which replaces the error model's tissue terms. See docs/wound.md.
"""

from __future__ import annotations

import functools
import itertools
import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from suture_planner.core.error_model import JOINT_COUNT, ErrorModel, TissueUncertainty
from suture_planner.core.errors import InvalidInputError
from suture_planner.core.model import CONSTRAINT_NAMES, SutureParameters
from suture_planner.core.prediction import DEFAULT_SAMPLES, SOURCES, Stitch, error_scales, outcome
from suture_planner.core.robot_error import RobotSensitivity, stitch_sensitivity
from suture_planner.core.trajectory import Phase

#: Draw columns shared by every stitch of a wound: the tissue measurement (SOURCES[:6]).
SHARED_SOURCES = SOURCES[:6]
#: The sensor noise's share (std) in a measured bite's along-line shift, against a noise held
#: over the stitch: the bite is the mid-point of the entry and exit crossings, each found
#: between two samples of white noise (weights 1 - f and f, mean square sum 2/3), so its
#: variance is (2/3 + 2/3) / 4 = 1/3 of the held noise's (docs/wound.md, Calibration).
BITE_NOISE_SCALE = math.sqrt(1.0 / 3.0)


@dataclass(frozen=True)
class StitchPrediction:
    """One stitch of a wound prediction (mm, rad); ``std`` is None for a stitch that cannot be
    made (its P(success) is 0). ``along_line_std``: std of its bite's shift along the line."""

    index: int
    arm: str
    success_probability: float
    std: SutureParameters | None
    constraint_probability: dict[str, float]
    along_line_std: float
    robot: RobotSensitivity | None
    note: str = ""


@dataclass(frozen=True)
class WoundPrediction:
    """Joint prediction of a wound plan's stitches (in execution order).

    ``success_probability``: P(every stitch succeeds) from the joint draws;
    ``independent_success_probability``: the product of the stitches' own, for comparison;
    ``spacing_std`` (mm): std of the spacing error of each neighbouring pair (execution order).
    """

    stitches: tuple[StitchPrediction, ...]
    success_probability: float
    independent_success_probability: float
    spacing_std: tuple[float, ...]
    samples: int
    seed: int
    error_model: ErrorModel

    @property
    def spacing_std_rms(self) -> float:
        """The pairs' spacing std pooled (root mean square; 0 with fewer than two stitches)."""
        return float(math.sqrt(np.mean(np.square(self.spacing_std)))) if self.spacing_std else 0.0

    @property
    def min_stitch_probability(self) -> float:
        return min((s.success_probability for s in self.stitches), default=0.0)


def mid_drive_sample(trajectory) -> int:
    """Index of the sample half-way through the drive (the linearisation point)."""
    drive = np.flatnonzero(trajectory.phase == Phase.DRIVE)
    return int(drive[len(drive) // 2]) if drive.size else len(trajectory.phase) // 2


def stitch_robot_map(stitch) -> RobotSensitivity | None:
    """The robot map of a served :class:`~suture_planner.core.wound_planner.StitchPlan` at its
    own driver and joints; None if the stitch is not served (no joints)."""
    if not stitch.ok or stitch.driver_arm not in stitch.joints:
        return None
    q = stitch.joints[stitch.driver_arm][mid_drive_sample(stitch.trajectory)]
    model = stitch.model
    bite = 0.5 * (np.asarray(model.entry_point_mm) + np.asarray(model.exit_point_mm))
    sensitivity = stitch_sensitivity(stitch.driver_arm, q, stitch.frame, model.center_mm, bite)
    # Along the line as laid out (first point to last), whichever way the stitch is executed.
    sign = float(np.sign(stitch.frame[:3, 1] @ stitch.site.frame[:3, 1])) or 1.0
    return replace(sensitivity, along_line=sign * sensitivity.along_line)


def model_stitch(stitch, matrix: np.ndarray) -> Stitch:
    """The prediction's :class:`~suture_planner.core.prediction.Stitch` of a wound stitch."""
    model = stitch.model
    return Stitch(stitch.site.tissue, model.constraints, float(model.center_mm[0]),
                  float(model.center_mm[1]), float(model.needle.diameter_mm),
                  float(model.needle.shape), matrix)


@dataclass(frozen=True)
class WoundDraws:
    """Standardised joint draws of a wound: shared tissue (N, 6), per stitch grasp (n, N, 2)
    and joint noise (n, N, 7), per arm joint offsets {arm: (N, 7)}."""

    tissue: np.ndarray
    grasp: np.ndarray
    noise: np.ndarray
    offsets: dict[str, np.ndarray]

    @classmethod
    @functools.lru_cache(maxsize=2)
    def draw(cls, stitches: int, samples: int, seed: int) -> WoundDraws:
        """The draws of a seed (read-only, kept: the robust choice predicts its nominal plan
        and its candidates from the same draws)."""
        if samples < 2:
            raise InvalidInputError("samples", f"must be at least 2, got {samples}")
        rng = np.random.default_rng([seed, 28])
        tissue = rng.standard_normal((samples, len(SHARED_SOURCES)))
        offsets = {arm: rng.standard_normal((samples, JOINT_COUNT)) for arm in ("right", "left")}
        grasp = rng.standard_normal((stitches, samples, 2))
        noise = rng.standard_normal((stitches, samples, JOINT_COUNT))
        for array in (tissue, grasp, noise, *offsets.values()):
            array.flags.writeable = False
        return cls(tissue, grasp, noise, offsets)

    def errors(self, model: ErrorModel, number: int, arm: str) -> np.ndarray:
        """The error vectors (N, sources + joints) in model units of stitch ``number``."""
        scales = error_scales(model)
        joints = (self.offsets[arm] * np.asarray(model.joint_offset_std)
                  + self.noise[number] * np.asarray(model.joint_noise_std))
        return np.hstack([self.tissue * scales[:6], self.grasp[number] * scales[6:8], joints])

    def bite_joint_errors(self, model: ErrorModel, number: int, arm: str) -> np.ndarray:
        """The joint errors (N, 7) that shift stitch ``number``'s measured bite: the offsets,
        and the sensor noise at :data:`BITE_NOISE_SCALE` of its std."""
        return (self.offsets[arm] * np.asarray(model.joint_offset_std)
                + self.noise[number] * (BITE_NOISE_SCALE * np.asarray(model.joint_noise_std)))


def _stitch_outcome(stitch, robot: RobotSensitivity, errors: np.ndarray,
                    bite_joints: np.ndarray) -> tuple[StitchPrediction, np.ndarray, np.ndarray]:
    out = outcome(model_stitch(stitch, robot.matrix), errors)
    ok = np.ones(errors.shape[0], dtype=bool)
    for name in CONSTRAINT_NAMES:
        ok &= out.margins[name] >= 0.0
    with warnings.catch_warnings():  # a draw whose circle misses the tissue is NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        std = np.nanstd(out.parameters, axis=1)
    along = bite_joints @ robot.along_line
    prediction = StitchPrediction(
        stitch.index, stitch.driver_arm, float(ok.mean()),
        SutureParameters(*(float(v) for v in std)),
        {name: float(np.mean(out.margins[name] >= 0.0)) for name in CONSTRAINT_NAMES},
        float(np.std(along)), robot, robot.note)
    return prediction, ok, along


def predict_wound(plan, model: ErrorModel | None = None, samples: int = DEFAULT_SAMPLES,
                  seed: int = 0, tissue: TissueUncertainty | None = None,
                  robot_maps: dict[int, RobotSensitivity] | None = None) -> WoundPrediction:
    """Joint prediction of a :class:`~suture_planner.core.wound_planner.WoundPlan` (module
    doc). ``tissue``: a wound estimate's uncertainty, replacing the model's tissue terms;
    ``robot_maps``: precomputed robot maps by stitch index (else linearised here)."""
    model = ErrorModel() if model is None else model
    if not isinstance(model, ErrorModel):
        raise InvalidInputError("error_model", f"must be an ErrorModel, got {model!r}")
    if tissue is not None:
        model = tissue.applied_to(model)
    draws = WoundDraws.draw(len(plan.stitches), samples, seed)
    every = np.ones(samples, dtype=bool)
    predictions, alongs = [], []
    for number, stitch in enumerate(plan.stitches):
        robot = (robot_maps or {}).get(stitch.index) or stitch_robot_map(stitch)
        if robot is None:
            reason = stitch.reason or "the stitch cannot be made"
            predictions.append(StitchPrediction(stitch.index, stitch.driver_arm, 0.0, None, {},
                                                math.nan, None, reason))
            alongs.append(np.full(samples, math.nan))
            every[:] = False
            continue
        prediction, ok, along = _stitch_outcome(
            stitch, robot, draws.errors(model, number, stitch.driver_arm),
            draws.bite_joint_errors(model, number, stitch.driver_arm))
        predictions.append(prediction)
        alongs.append(along)
        every &= ok
    spacing = tuple(float(np.std(b - a)) for a, b in itertools.pairwise(alongs))
    independent = float(np.prod([p.success_probability for p in predictions]))
    return WoundPrediction(tuple(predictions), float(every.mean()) if predictions else 0.0,
                           independent, spacing, samples, seed, model)
