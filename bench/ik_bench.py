"""IK benchmark for raven_bridge: cold single-pose and warm trajectory throughput, convergence.

Poses are reachable by construction: random joints uniform within the software limits (seeded)
→ T = fk(q). Cold: ``RavenArm.ik(T)`` from home (closed-form seed, §10) and, for comparison,
plain Levenberg–Marquardt from home without it. Warm: ``ik_trajectory`` along smooth random
joint-space paths. Run from the repo root:
``PYTHONPATH=. python bench/ik_bench.py [--poses 1000] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from raven_bridge.robot import joints
from raven_bridge.robot.kinematics import RavenArm


def random_joints(arm: RavenArm, count: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform random software joints within the limits (jaws with opening in the limits)."""
    return rng.uniform(arm.lower, arm.upper, size=(count, 7))


def smooth_path(arm: RavenArm, count: int, rng: np.random.Generator) -> np.ndarray:
    """A smooth joint path inside the limits: random sinusoids around a random centre."""
    span = arm.upper - arm.lower
    centre = arm.lower + span * rng.uniform(0.3, 0.7, 7)
    phase = rng.uniform(0.0, 2.0 * np.pi, 7)
    s = np.linspace(0.0, 2.0 * np.pi, count)[:, None]
    return centre + 0.25 * span * np.sin(s + phase)


class Clock:
    """Wall-clock and process CPU time of a block (CPU time is robust to a busy machine)."""

    def __enter__(self) -> Clock:
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *_: object) -> None:
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu

    def rates(self, count: int) -> str:
        return f"{count / self.wall:7.0f} poses/s wall, {count / self.cpu:7.0f} poses/s CPU"


def bench_cold(arm: RavenArm, q: np.ndarray, analytic: bool) -> tuple[Clock, float, float]:
    """(timing, fraction converged, mean LM iterations) of single-pose IK from home."""
    targets = arm.fk(q)
    with Clock() as clock:
        results = [
            arm.ik(target, opening=qi[5] + qi[6], analytic_seed=analytic)
            for target, qi in zip(targets, q, strict=True)
        ]
    converged = [
        r.success and np.allclose(arm.fk(r.q), t, atol=1e-6)
        for r, t in zip(results, targets, strict=True)
    ]
    return clock, float(np.mean(converged)), float(np.mean([r.iterations for r in results]))


def bench_warm(arm: RavenArm, paths: list[np.ndarray]) -> tuple[Clock, float, float]:
    """(timing, fraction converged, mean LM iterations) of warm-started trajectory IK."""
    targets = [arm.fk(path) for path in paths]
    with Clock() as clock:
        results = [
            arm.ik_trajectory(t, q_seed=path[0], opening=path[0, 5] + path[0, 6])
            for t, path in zip(targets, paths, strict=True)
        ]
    success = np.concatenate([r.success for r in results])
    iterations = np.concatenate([r.iterations for r in results])
    return clock, float(success.mean()), float(iterations.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1000, help="poses per arm and mode")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    for name in ("left", "right"):
        arm = RavenArm(name)
        q = random_joints(arm, args.poses, rng)
        paths = [smooth_path(arm, 200, rng) for _ in range(max(1, args.poses // 200))]
        for path in paths:  # varying yaw at a constant opening, as a grasp holds it
            path[:, 5:] = np.column_stack(joints.jaws(0.5 * (path[:, 6] - path[:, 5]), 0.6))
        arm.ik(arm.fk(arm.home))  # warm up caches
        poses = sum(len(path) for path in paths)
        for label, (clock, ok, iters), count in (
            ("cold, closed-form seed + LM", bench_cold(arm, q, analytic=True), len(q)),
            ("cold, plain LM from home   ", bench_cold(arm, q, analytic=False), len(q)),
            ("warm trajectory            ", bench_warm(arm, paths), poses),
        ):
            print(
                f"{name:5s} {label}: {clock.rates(count)}, converged {100 * ok:6.2f} % "
                f"of {count}, mean LM iterations {iters:.2f}"
            )


if __name__ == "__main__":
    main()
