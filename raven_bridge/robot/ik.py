"""Damped least-squares IK on a Pinocchio chain, in the spirit of Pink: small composable pieces.

* :func:`task_error`  – frame pose error (world-aligned position + rotation error) and Jacobian.
* :func:`dls_step`    – damped least-squares / Levenberg–Marquardt step.
* :func:`clamp`       – joint-limit handling by projection onto the box [lower, upper].
* :func:`diagnose`    – why a solve stopped short: joint limit, singular, or unreachable.
* :func:`solve`       – the LM loop with adaptive damping (×0.1 on success, ×10 on failure).

Each iteration costs one ``pin.computeFrameJacobian`` (LOCAL_WORLD_ALIGNED, which also updates
the frame placement), one ``pin.log3`` and a 6x6 Cholesky solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack


class IKStatus(str, Enum):
    """Outcome of an IK solve."""

    SUCCESS = "success"
    UNREACHABLE = "unreachable"  # outside the workspace (no solution with insertion in range)
    JOINT_LIMIT = "joint_limit"  # reachable, but only with some joint outside its limits
    SINGULAR = "singular"  # stopped at a singular configuration
    MAX_ITERATIONS = "max_iterations"  # still improving when the iteration budget ran out


@dataclass(frozen=True)
class IKOptions:
    """Solver settings: tolerances (m, rad), iteration budget and LM damping range."""

    position_tolerance: float = 1e-9
    orientation_tolerance: float = 1e-9
    max_iterations: int = 100
    initial_damping: float = 1e-6
    min_damping: float = 1e-12
    max_damping: float = 1e6
    singular_value: float = 1e-6


@dataclass(frozen=True)
class IKResult:
    """IK outcome, like scipy's OptimizeResult: ``q`` is the best joint vector found."""

    q: np.ndarray
    success: bool
    reason: IKStatus
    iterations: int
    position_error: float
    orientation_error: float

    @property
    def ok(self) -> bool:
        """The project's result convention (docs/architecture.md): the pose was solved."""
        return self.success

    def unwrap(self) -> np.ndarray:
        """``q`` if the solve succeeded, else raise :class:`IKError`."""
        if not self.success:
            raise IKError(self)
        return self.q


@dataclass(frozen=True)
class TrajectoryIKResult:
    """IK of a pose sequence: per-pose joints (N, 7) and outcome arrays (N,)."""

    q: np.ndarray
    success: np.ndarray
    reason: tuple[IKStatus, ...]
    iterations: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray

    @property
    def ok(self) -> bool:
        """True if every pose was solved."""
        return bool(self.success.all())

    @property
    def first_failure(self) -> int | None:
        """Index of the first unsolved pose, or None."""
        failed = np.flatnonzero(~self.success)
        return int(failed[0]) if len(failed) else None

    @property
    def failure_reason(self) -> IKStatus | None:
        """Why the first unsolved pose failed, or None."""
        index = self.first_failure
        return None if index is None else self.reason[index]

    def unwrap(self) -> np.ndarray:
        """``q`` (N, 7) if every pose was solved, else raise :class:`IKError` for the first."""
        index = self.first_failure
        if index is not None:
            raise IKError(
                IKResult(
                    q=self.q[index],
                    success=False,
                    reason=self.reason[index],
                    iterations=int(self.iterations[index]),
                    position_error=float(self.position_error[index]),
                    orientation_error=float(self.orientation_error[index]),
                ),
                index,
            )
        return self.q


class IKError(RuntimeError):
    """An IK solution was required (``unwrap``) but the solve failed; carries the result."""

    def __init__(self, result: IKResult, index: int | None = None) -> None:
        where = "" if index is None else f" at pose {index}"
        super().__init__(
            f"IK failed{where}: {result.reason.value} (position error "
            f"{result.position_error:.3g} m, orientation error {result.orientation_error:.3g} rad)"
        )
        self.result = result
        self.index = index


def task_error(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    frame_id: int,
    rotation: np.ndarray,
    translation: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Error (6,) = (target − current position, world rotation error R·log3(Rᵀ R*)) and the
    LOCAL_WORLD_ALIGNED frame Jacobian (6, nv), so J·dq ≈ error to first order."""
    jacobian = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
    placement = data.oMf[frame_id]
    current = placement.rotation
    error = np.empty(6)
    error[:3] = translation - placement.translation
    error[3:] = current @ pin.log3(current.T @ rotation)
    return error, jacobian


def dls_step(jacobian: np.ndarray, error: np.ndarray, damping: float) -> np.ndarray | None:
    """Solve (JᵀJ + λI) dq = Jᵀe; None if the damped system is numerically singular."""
    hessian = jacobian.T @ jacobian
    hessian.flat[:: hessian.shape[0] + 1] += damping
    _, step, info = lapack.dposv(hessian, jacobian.T @ error)
    return step if info == 0 else None


def clamp(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Project q onto the joint-limit box."""
    return np.minimum(np.maximum(q, lower), upper)


def diagnose(
    jacobian: np.ndarray,
    error: np.ndarray,
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    options: IKOptions,
) -> IKStatus:
    """Classify a stalled solve: a limit blocks the descent direction Jᵀe, or J is singular,
    or the pose is out of reach (a local minimum of the error with free joints)."""
    descent = jacobian.T @ error
    margin = 1e-9
    blocked = ((q <= lower + margin) & (descent < 0)) | ((q >= upper - margin) & (descent > 0))
    if blocked.any():
        return IKStatus.JOINT_LIMIT
    if np.linalg.svd(jacobian, compute_uv=False)[-1] < options.singular_value:
        return IKStatus.SINGULAR
    return IKStatus.UNREACHABLE


def solve(
    model: pin.Model,
    data: pin.Data,
    frame_id: int,
    target: np.ndarray,
    q0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    options: IKOptions,
) -> IKResult:
    """Levenberg–Marquardt from ``q0`` towards the frame pose ``target`` (4x4, model world),
    staying inside [lower, upper]. ``iterations`` counts LM steps (0: the seed was a solution)."""
    rotation, translation = target[:3, :3], target[:3, 3]
    q = clamp(np.asarray(q0, dtype=float), lower, upper)
    error, jacobian = task_error(model, data, q, frame_id, rotation, translation)
    cost = error @ error
    damping = options.initial_damping
    iterations = 0
    stalled = False
    while not _converged(error, options):
        if iterations == options.max_iterations or damping > options.max_damping:
            stalled = damping > options.max_damping
            break
        iterations += 1
        step = dls_step(jacobian, error, damping)
        if step is not None:
            q_new = clamp(q + step, lower, upper)
            error_new, jacobian_new = task_error(
                model, data, q_new, frame_id, rotation, translation
            )
            cost_new = error_new @ error_new
            if cost_new < cost:
                q, error, jacobian, cost = q_new, error_new, jacobian_new, cost_new
                damping = max(damping * 0.1, options.min_damping)
                continue
        damping *= 10.0
    success = _converged(error, options)
    if success:
        reason = IKStatus.SUCCESS
    elif stalled:
        reason = diagnose(jacobian, error, q, lower, upper, options)
    else:
        reason = IKStatus.MAX_ITERATIONS
    return IKResult(
        q=q,
        success=success,
        reason=reason,
        iterations=iterations,
        position_error=float(np.linalg.norm(error[:3])),
        orientation_error=float(np.linalg.norm(error[3:])),
    )


def _converged(error: np.ndarray, options: IKOptions) -> bool:
    return bool(
        error[0] ** 2 + error[1] ** 2 + error[2] ** 2 <= options.position_tolerance**2
        and error[3] ** 2 + error[4] ** 2 + error[5] ** 2 <= options.orientation_tolerance**2
    )
