"""Closed-form Raven II IK (docs/raven2.md §10): seeds the Pinocchio solver, and solves whole
pose sequences at once along one branch (``RavenArm.ik_branch``).

Geometry from the modified-DH tables of §3 (S1 ``r2_kinematics``): frames 0–2 sit at the RCM,
the wrist point is w = (q3 − 0.470)·z3 and the tool point is p = w + Lw·x5 with x5 ⟂ z6, so x5 is
± the unit component of p perpendicular to z6 (§10 step 1). Each of the 8 branches (sign of x5,
insertion 0.47 ∓ r, elbow ±acos) fixes z3 and thus θ1, θ2; θ4, θ5, θ6 follow from
R36 = Rz(θ4)·Ry(−θ5)·Rz(−θ6)·Rx(π) (a ZYZ decomposition; sin(−θ5) > 0 for |q5| < 90°).
Unlike S1 this never aborts a whole pose because one wrist candidate is near the RCM.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from raven_bridge.robot.joints import check_arm

D4 = -0.470
"""Tool shaft: RCM-side frame 3 to the wrist point, m (S1 r2_kinematics.h)."""
LW = 0.013
"""Wrist axis to jaw axis, m (RAVEN tools, S1 r2_kinematics.h)."""


def _rx(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rz(angles: np.ndarray) -> np.ndarray:
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros((*np.shape(angles), 3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    out[..., 2, 2] = 1.0
    return out


@dataclass(frozen=True)
class _ArmDH:
    """Constant parts of one arm's §3 table."""

    alpha0: float
    alpha1: float
    alpha2: float
    theta3: float
    theta_offset: np.ndarray  # software joint → DH θ for (q1, q2, q4, q5, q6)

    @property
    def rx0(self) -> np.ndarray:
        return _rx(self.alpha0)

    @property
    def rx1(self) -> np.ndarray:
        return _rx(self.alpha1)

    @property
    def rx2_rz3(self) -> np.ndarray:
        """RotX(α2)·RotZ(θ3)."""
        return _rx(self.alpha2) @ _rz(np.array(self.theta3))


_DEG = np.pi / 180.0
_DH = {
    "left": _ArmDH(0.0, 75 * _DEG, 128 * _DEG, 90 * _DEG, np.array([205, 180, 0, -90, 0]) * _DEG),
    "right": _ArmDH(np.pi, 75 * _DEG, 52 * _DEG, -90 * _DEG, np.array([25, 0, 0, -90, 0]) * _DEG),
}
_CONSTANTS = {arm: (dh.rx0, dh.rx1, dh.rx2_rz3) for arm, dh in _DH.items()}
_INSERTION_WEIGHT = 1e4  # §10: an insertion difference ×100 (1 cm) counts like 1 rad
_ROLL = 3
#: Chain joints that are angles (the insertion, index 2, is a length).
ANGLES = [0, 1, 3, 4, 5]
_RX_PI = _rx(np.pi)
# branches: x5 = sign·u, q3 = 0.47 − inside·r, θ2 = elbow·acos(…)
_SIGN = np.array([1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0])
_INSIDE = np.array([1.0, 1.0, -1.0, -1.0, 1.0, 1.0, -1.0, -1.0])
_ELBOW = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
BRANCHES = tuple(range(len(_SIGN)))


def wrap(angles: np.ndarray) -> np.ndarray:
    """Angles wrapped to [−π, π)."""
    return (angles + np.pi) % (2.0 * np.pi) - np.pi


def analytic_candidates(arm: str, target: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """All exact chain solutions (K ≤ 8, 6) = (q1, q2, q3, q4, q5, yaw) for a tool pose (4x4,
    arm base frame), joint limits ignored, angles wrapped to [−π, π). Empty if none exists."""
    q, valid = branch_solutions(arm, np.asarray(target, dtype=float)[None], tol=tol)
    return q[0][valid[0]]


def branch_solutions(arm: str, targets: np.ndarray, branches: Sequence[int] = BRANCHES,
                     tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """The chain solutions of ``branches`` (indices of the 8) for tool poses (N, 4, 4) at once:
    joints (N, B, 6) as in :func:`analytic_candidates` and whether each exists (N, B). A
    branch keeps its index from pose to pose, so following one follows one continuous
    solution."""
    dh = _DH[check_arm(arm)]
    chosen = list(branches)
    sign, inside, elbow = _SIGN[chosen], _INSIDE[chosen], _ELBOW[chosen]
    rx0, rx1, rx2_rz3 = _CONSTANTS[arm]
    rot, p = targets[:, :3, :3], targets[:, :3, 3]
    z6 = rot[:, :, 2]
    perp = p - np.einsum("ni,ni->n", p, z6)[:, None] * z6
    norm = np.sqrt(np.einsum("ni,ni->n", perp, perp))
    # On the jaw axis line through the RCM x5 is undefined: no branch exists there.
    u = perp / np.maximum(norm, tol)[:, None]

    wrist = p[:, None, :] - (LW * sign)[None, :, None] * u[:, None, :]
    r = np.sqrt(np.einsum("nbi,nbi->nb", wrist, wrist))
    q3 = -D4 - inside * r
    z3 = wrist * (-inside / np.maximum(r, tol))[..., None]
    v = z3 @ rx0  # z3 before the α0 rotation: Rx(α0)ᵀ z3
    s1, c1, s2, c2 = np.sin(dh.alpha1), np.cos(dh.alpha1), np.sin(dh.alpha2), np.cos(dh.alpha2)
    cos_t2 = (c1 * c2 - v[..., 2]) / (s1 * s2)
    valid = (norm >= tol)[:, None] & (r > tol) & (np.abs(cos_t2) <= 1.0 + 1e-12)
    t2 = elbow * np.arccos(np.clip(cos_t2, -1.0, 1.0))
    t1 = np.arctan2(v[..., 1], v[..., 0]) - np.arctan2(-c1 * s2 * np.cos(t2) - s1 * c2,
                                                       s2 * np.sin(t2))

    r03 = rx0 @ _rz(t1) @ rx1 @ _rz(t2) @ rx2_rz3
    m = np.swapaxes(r03, -1, -2) @ (rot @ _RX_PI)[:, None]  # R36·Rx(π) = Rz(θ4) Ry(−θ5) Rz(−θ6)
    t4 = np.arctan2(m[..., 1, 2], m[..., 0, 2])
    t5 = -np.arctan2(np.hypot(m[..., 0, 2], m[..., 1, 2]), m[..., 2, 2])
    t6 = -np.arctan2(m[..., 2, 1], -m[..., 2, 0])

    x5 = (np.cos(t6)[..., None] * rot[:, None, :, 0]
          - np.sin(t6)[..., None] * rot[:, None, :, 1])  # R06·Rz(−θ6)·x̂
    miss = x5 - sign[None, :, None] * u[:, None, :]
    valid &= np.einsum("nbi,nbi->nb", miss, miss) < tol**2
    q = np.stack((t1, t2, q3, t4, t5, t6), axis=-1)
    q[..., ANGLES] = wrap(q[..., ANGLES] - dh.theta_offset)
    return q, valid


def nearest_within_limits(
    candidates: np.ndarray, reference: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray | None:
    """The candidate inside [lower, upper] nearest ``reference`` (§10 metric), trying roll ± 2π
    since the roll range exceeds one turn; None if no candidate fits the limits."""
    shifts = np.array([0.0, -2.0 * np.pi, 2.0 * np.pi])
    options = np.repeat(candidates, len(shifts), axis=0)
    options[:, _ROLL] += np.tile(shifts, len(candidates))
    options = options[np.all((options >= lower) & (options <= upper), axis=1)]
    if len(options) == 0:
        return None
    weights = np.ones(candidates.shape[1])
    weights[2] = _INSERTION_WEIGHT
    return options[np.argmin(((options - reference) ** 2) @ weights)]
