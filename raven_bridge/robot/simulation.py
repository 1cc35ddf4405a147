"""Simulated Raven II arm for the mock driver (no ROS): setpoints, tracking dynamics, sensor.

One :class:`ArmSimulation` per arm is stepped at a fixed period ``dt`` (1 ms in the driver):

1. setpoint: hold, a :class:`JointPath` (an accepted trajectory) or a streamed servo target
   approached on a straight joint-space line at the speed of the joint its velocity limit
   constrains most (all joints arrive together); a servo watchdog holds when commands stop
   arriving;
2. :class:`TrackingDynamics`: each joint follows the setpoint as a first-order lag (time
   constant) or a second-order system (bandwidth, damping ratio), integrated exactly for a
   command held over the step (zero-order hold), so the step size does not change the response;
3. :class:`JointSensor`: the measurement is the true position ``latency`` old, plus a constant
   per-joint offset (the steady error of a cable-driven arm) and seeded Gaussian noise.

Trajectory outcomes use :class:`raven_bridge.robot.trajectory_checks.ErrorCode`. Every random draw
comes from a ``numpy.random.Generator`` the caller seeds, so a run repeats exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from scipy.linalg import expm

from raven_bridge.robot.trajectory_checks import CheckedTrajectory, ErrorCode, JointLimits


@dataclass(frozen=True)
class SimConfig:
    """Simulation settings (s, Hz; per-joint arrays in arm joint order)."""

    dt: float = 0.001
    dynamics: str = "first_order"
    """"first_order" (``time_constant``) or "second_order" (``bandwidth``, ``damping_ratio``)."""
    time_constant: float = 0.01
    bandwidth: float = 20.0
    """Natural frequency of the second-order model, Hz."""
    damping_ratio: float = 1.0
    latency: float = 0.002
    noise_std: tuple[float, ...] = (0.0,) * 7
    joint_offset: tuple[float, ...] = (0.0,) * 7
    path_tolerance: tuple[float, ...] = (0.0,) * 7
    """Largest |measured − desired| while moving; 0 = not checked for that joint."""
    goal_tolerance: tuple[float, ...] = (0.0,) * 7
    """Largest |measured − final| to succeed; 0 = not checked for that joint."""
    goal_time_tolerance: float = 0.5
    """Time after the trajectory's end allowed to settle within ``goal_tolerance``."""
    servo_timeout: float = 0.1


PATH_ARRAYS = ("times", "coefficients", "final", "final_velocity")
"""The arrays that define a :class:`JointPath` (see :meth:`JointPath.arrays`)."""


class JointPath:
    """Interpolation of a :class:`CheckedTrajectory`: cubic Hermite with velocities, else linear.

    Each segment is stored as a cubic in s = (t − t_i)/h_i (linear: the cubic and square terms
    are 0), and :meth:`sample` keeps a segment cursor, so sampling at increasing times is O(1).
    A path is nothing but the numpy arrays of :data:`PATH_ARRAYS`, so it can be rebuilt without
    a copy on memory another process filled (:meth:`from_arrays`).
    """

    def __init__(self, trajectory: CheckedTrajectory) -> None:
        final_velocity = (
            np.zeros_like(trajectory.positions[-1])
            if trajectory.velocities is None
            else trajectory.velocities[-1].copy()
        )
        q0, q1 = trajectory.positions[:-1], trajectory.positions[1:]
        h = np.diff(trajectory.times)[:, None]
        if trajectory.velocities is None:
            cubic = square = np.zeros_like(q0)
            slope = q1 - q0
        else:
            slope, m1 = trajectory.velocities[:-1] * h, trajectory.velocities[1:] * h
            cubic = 2.0 * (q0 - q1) + slope + m1
            square = 3.0 * (q1 - q0) - 2.0 * slope - m1
        self._set(trajectory.times, np.stack((cubic, square, slope, q0), axis=1),  # (N-1, 4, J)
                  trajectory.positions[-1].copy(), final_velocity)

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> JointPath:
        """The path defined by ``arrays`` (as :meth:`arrays` gives them), used as they are."""
        path = cls.__new__(cls)
        path._set(*(arrays[name] for name in PATH_ARRAYS))
        return path

    def _set(self, times: np.ndarray, coefficients: np.ndarray, final: np.ndarray,
             final_velocity: np.ndarray) -> None:
        self.times = times
        self.duration = float(times[-1])
        self.final = final
        self._final_velocity = final_velocity
        self._coefficients = coefficients
        self._segment = 0

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays of :data:`PATH_ARRAYS` that define this path."""
        return dict(zip(PATH_ARRAYS, (self.times, self._coefficients, self.final,
                                      self._final_velocity), strict=True))

    def sample(self, t: float, position: np.ndarray, velocity: np.ndarray) -> None:
        """Write the desired position and velocity at time ``t`` (s) into the given arrays."""
        if t >= self.duration:
            position[:] = self.final
            velocity[:] = self._final_velocity
            return
        t = max(t, 0.0)
        times = self.times
        while times[self._segment + 1] <= t:
            self._segment += 1
        while self._segment > 0 and times[self._segment] > t:
            self._segment -= 1
        i = self._segment
        start = float(times[i])
        h = float(times[i + 1]) - start
        s = (t - start) / h
        coefficients = self._coefficients[i]
        np.dot(np.array((s * s * s, s * s, s, 1.0)), coefficients, out=position)
        np.dot(np.array((3.0 * s * s / h, 2.0 * s / h, 1.0 / h, 0.0)), coefficients, out=velocity)


class TrackingDynamics:
    """Per-joint linear tracking of a command held over each step, integrated in closed form."""

    def __init__(self, config: SimConfig, initial: np.ndarray) -> None:
        self.position = np.array(initial, dtype=float)
        self.velocity = np.zeros_like(self.position)
        dt = config.dt
        if config.dynamics == "first_order":
            if config.time_constant < 0.0:
                raise ValueError("time_constant must be >= 0")
            self._second_order = False
            self._tau = config.time_constant
            self._decay = math.exp(-dt / config.time_constant) if config.time_constant else 0.0
        elif config.dynamics == "second_order":
            if config.bandwidth <= 0.0 or config.damping_ratio <= 0.0:
                raise ValueError("bandwidth and damping_ratio must be > 0")
            omega = 2.0 * math.pi * config.bandwidth
            system = np.array([[0.0, 1.0], [-omega * omega, -2.0 * config.damping_ratio * omega]])
            self._second_order = True
            (self._a11, self._a12), (self._a21, self._a22) = expm(system * dt)
        else:
            raise ValueError(
                f"dynamics must be 'first_order' or 'second_order', got {config.dynamics!r}"
            )

    def step(self, command: np.ndarray) -> None:
        """Advance one step towards ``command`` (exact for a constant command)."""
        error = self.position - command
        if self._second_order:
            velocity = self.velocity
            self.position = command + self._a11 * error + self._a12 * velocity
            self.velocity = self._a21 * error + self._a22 * velocity
        else:
            error *= self._decay
            self.position = command + error
            self.velocity = -error / self._tau if self._tau else np.zeros_like(error)

    def brake(self) -> None:
        """Stop dead where the joint is (velocity 0)."""
        self.velocity = np.zeros_like(self.position)


class JointSensor:
    """Measured joints: true values ``latency_steps`` old, plus offset and seeded noise.

    Velocity is reported delayed but without noise (the driver differentiates filtered values).
    """

    def __init__(
        self,
        initial: np.ndarray,
        latency_steps: int,
        offset: np.ndarray,
        noise_std: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        self._history = np.tile(np.asarray(initial, dtype=float), (latency_steps + 1, 1))
        self._velocity_history = np.zeros_like(self._history)
        self._index = 0
        self._offset = np.asarray(offset, dtype=float)
        self._noise_std = np.asarray(noise_std, dtype=float)
        self._rng = rng
        self.position = self._history[0] + self._offset
        self.velocity = np.zeros_like(self.position)

    def measure(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Record the true state of this step; update :attr:`position` and :attr:`velocity`."""
        self._history[self._index] = position
        self._velocity_history[self._index] = velocity
        self._index = (self._index + 1) % len(self._history)
        # The oldest entry (the next one to be overwritten) is latency_steps old.
        self.position = (
            self._history[self._index]
            + self._offset
            + self._noise_std * self._rng.standard_normal(len(self._offset))
        )
        self.velocity = self._velocity_history[self._index].copy()


class Mode(Enum):
    HOLD = "hold"
    TRAJECTORY = "trajectory"
    SERVO = "servo"


@dataclass(frozen=True)
class Outcome:
    """How a trajectory ended."""

    code: ErrorCode
    message: str


class ArmSimulation:
    """One arm: setpoint generation, tracking dynamics and sensor, stepped every ``dt``.

    Not thread-safe: the driver calls every method under one lock.
    """

    def __init__(
        self,
        limits: JointLimits,
        initial: np.ndarray,
        config: SimConfig,
        rng: np.random.Generator,
    ) -> None:
        self.limits = limits
        self.config = config
        self.dynamics = TrackingDynamics(config, initial)
        self.sensor = JointSensor(
            initial,
            round(config.latency / config.dt),
            np.asarray(config.joint_offset, dtype=float),
            np.asarray(config.noise_std, dtype=float),
            rng,
        )
        self.setpoint = np.array(initial, dtype=float)
        self.setpoint_velocity = np.zeros_like(self.setpoint)
        self.mode = Mode.HOLD
        self.estopped = False
        self.tick = 0
        self.outcome: Outcome | None = None
        """Set when a trajectory ends (success or not); cleared by the next start."""
        self.watchdog_tripped = False
        """Set when the servo watchdog stops motion; the driver clears it after warning."""
        self._path: JointPath | None = None
        self._start_tick = 0
        self._servo_target = self.setpoint.copy()
        self._servo_tick = 0
        self._path_tolerance = np.asarray(config.path_tolerance, dtype=float)
        self._goal_tolerance = np.asarray(config.goal_tolerance, dtype=float)
        self._servo_step = limits.velocity * config.dt
        self._servo_timeout_ticks = 0
        self.set_servo_timeout(config.servo_timeout)

    @property
    def measured(self) -> np.ndarray:
        return self.sensor.position

    @property
    def measured_velocity(self) -> np.ndarray:
        return self.sensor.velocity

    @property
    def busy(self) -> bool:
        return self.mode is Mode.TRAJECTORY

    @property
    def trajectory_time(self) -> float:
        """Seconds since the running trajectory started (negative before a delayed start)."""
        return (self.tick - self._start_tick) * self.config.dt

    def set_servo_timeout(self, seconds: float) -> None:
        """Hold when no servo target has come for ``seconds`` (> 0; at least one period)."""
        if not seconds > 0.0:
            raise ValueError(f"servo_timeout must be > 0 s, got {seconds}")
        self._servo_timeout_ticks = max(round(seconds / self.config.dt), 1)

    def start_trajectory(self, trajectory: CheckedTrajectory, delay: float = 0.0) -> None:
        """Run a checked trajectory (which starts at the current setpoint) after ``delay`` s."""
        self.start_path(JointPath(trajectory), delay)

    def start_path(self, path: JointPath, delay: float = 0.0) -> None:
        """Run a prepared :class:`JointPath` (from the current setpoint) after ``delay`` s."""
        if self.estopped or self.busy:
            raise RuntimeError("arm is e-stopped or busy")
        self._path = path
        self._start_tick = self.tick + max(round(delay / self.config.dt), 0)
        self.outcome = None
        self.mode = Mode.TRAJECTORY

    @property
    def servo_target(self) -> np.ndarray:
        """Where a servo stream takes the arm (the setpoint when it is not streaming)."""
        return (self._servo_target if self.mode is Mode.SERVO else self.setpoint).copy()

    def servo(self, target: np.ndarray) -> bool:
        """Stream a joint target (clipped to the limits); False while e-stopped or executing."""
        if self.estopped or self.busy:
            return False
        self._servo_target = np.clip(target, self.limits.lower, self.limits.upper)
        self._servo_tick = self.tick
        self.mode = Mode.SERVO
        return True

    def stop(self, code: ErrorCode, message: str) -> None:
        """Hold where the arm is; end a running trajectory with ``code``."""
        if self.mode is Mode.TRAJECTORY:
            self.outcome = Outcome(code, message)
        self.mode = Mode.HOLD
        self._path = None
        self.setpoint = self.dynamics.position.copy()
        self.setpoint_velocity = np.zeros_like(self.setpoint)
        self.dynamics.brake()

    def estop(self) -> None:
        """Halt now and refuse motion until :meth:`reset_estop`."""
        self.stop(ErrorCode.ESTOPPED, "e-stop: motion halted")
        self.estopped = True

    def reset_estop(self) -> None:
        self.estopped = False

    def step(self) -> None:
        """Advance the arm by one period."""
        self.tick += 1
        if self.mode is Mode.SERVO:
            if self.tick - self._servo_tick > self._servo_timeout_ticks:
                self.stop(ErrorCode.SUCCESSFUL, "")
                self.watchdog_tripped = True
            else:
                # Straight towards the target, as fast as the slowest joint allows: every joint
                # arrives together, so a stream that arrives in bursts still follows its path.
                change = self._servo_target - self.setpoint
                ratio = float(np.max(np.abs(change) / self._servo_step))
                if ratio > 1.0:
                    change = change / ratio
                self.setpoint = self.setpoint + change
                self.setpoint_velocity = change / self.config.dt
        elif self.mode is Mode.TRAJECTORY:
            self._path.sample(
                (self.tick - self._start_tick) * self.config.dt,
                self.setpoint,
                self.setpoint_velocity,
            )
            # A cubic segment may overshoot between checked waypoints: never past a limit.
            np.clip(self.setpoint, self.limits.lower, self.limits.upper, out=self.setpoint)
        self.dynamics.step(self.setpoint)
        self.sensor.measure(self.dynamics.position, self.dynamics.velocity)
        if self.mode is Mode.TRAJECTORY:
            self._check_tolerances()

    def _check_tolerances(self) -> None:
        elapsed = self.tick - self._start_tick
        if elapsed * self.config.dt < self._path.duration:
            if elapsed >= 0:
                self._check(
                    self.setpoint, self._path_tolerance, ErrorCode.PATH_TOLERANCE_VIOLATED,
                    f"at t = {elapsed * self.config.dt:.3f} s",
                )
            return
        final = self._path.final
        error = np.abs(self.measured - final)
        checked = self._goal_tolerance > 0.0
        if not np.any(checked & (error > self._goal_tolerance)):
            self.mode = Mode.HOLD
            self._path = None
            self.outcome = Outcome(ErrorCode.SUCCESSFUL, "")
        elif elapsed * self.config.dt >= self._path.duration + self.config.goal_time_tolerance:
            self._check(
                final, self._goal_tolerance, ErrorCode.GOAL_TOLERANCE_VIOLATED,
                f"{self.config.goal_time_tolerance:.3f} s after the end",
            )

    def _check(
        self, desired: np.ndarray, tolerance: np.ndarray, code: ErrorCode, when: str
    ) -> None:
        """Stop with ``code`` if a checked joint's measured error exceeds its tolerance."""
        error = np.abs(self.measured - desired)
        over = (tolerance > 0.0) & (error > tolerance)
        if np.any(over):
            joint = int(np.argmax(over))
            self.stop(
                code,
                f"{self.limits.names[joint]} is {error[joint]:.6g} {self.limits.unit(joint)} "
                f"from the desired {desired[joint]:.6g} {when} (tolerance "
                f"{tolerance[joint]:.6g})",
            )
