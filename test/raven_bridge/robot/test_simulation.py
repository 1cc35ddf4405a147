"""Simulation core of the mock Raven II driver: dynamics, sensor, interpolation, arm modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raven_bridge.robot import joints
from raven_bridge.robot.simulation import (
    ArmSimulation,
    JointPath,
    JointSensor,
    Mode,
    SimConfig,
    TrackingDynamics,
)
from raven_bridge.robot.trajectory_checks import (
    CheckedTrajectory,
    ErrorCode,
    JointLimits,
    check_trajectory,
)

LIMITS = JointLimits(
    joints.joint_names("left"), joints.LOWER, joints.UPPER, joints.VELOCITY_LIMIT
)
HOME = np.array(joints.HOME)
STEP = np.array([0.1, 0.1, 0.005, 0.1, 0.1, 0.1, 0.1])
"""A move well within every joint's limits."""


def _arm(**config) -> ArmSimulation:
    return ArmSimulation(LIMITS, HOME, SimConfig(**config), np.random.default_rng(7))


def _move(sim: ArmSimulation, target: np.ndarray, duration: float) -> CheckedTrajectory:
    return check_trajectory(
        LIMITS.names, [duration], [list(target)], [], LIMITS, sim.setpoint
    )


def _run(sim: ArmSimulation, max_steps: int = 10_000) -> int:
    for step in range(max_steps):
        if sim.outcome is not None:
            return step
        sim.step()
    raise AssertionError("trajectory did not end")


# ---------------------------------------------------------------- dynamics
def test_first_order_matches_the_exponential_step_response() -> None:
    dynamics = TrackingDynamics(SimConfig(time_constant=0.02), np.zeros(7))
    command = np.full(7, 1.0)
    for _ in range(30):
        dynamics.step(command)
    expected = 1.0 - math.exp(-0.030 / 0.02)
    np.testing.assert_allclose(dynamics.position, expected, rtol=1e-12)
    np.testing.assert_allclose(dynamics.velocity, (1.0 - expected) / 0.02, rtol=1e-12)


@pytest.mark.parametrize("dynamics", ["first_order", "second_order"])
def test_the_step_size_does_not_change_the_response(dynamics: str) -> None:
    coarse = TrackingDynamics(SimConfig(dt=0.001, dynamics=dynamics), np.zeros(7))
    fine = TrackingDynamics(SimConfig(dt=0.0005, dynamics=dynamics), np.zeros(7))
    command = np.ones(7)
    for _ in range(40):
        coarse.step(command)
    for _ in range(80):
        fine.step(command)
    np.testing.assert_allclose(coarse.position, fine.position, rtol=1e-9)


def test_critically_damped_second_order_matches_the_closed_form() -> None:
    config = SimConfig(dynamics="second_order", bandwidth=10.0, damping_ratio=1.0)
    dynamics = TrackingDynamics(config, np.zeros(7))
    for _ in range(50):
        dynamics.step(np.ones(7))
    omega_t = 2.0 * math.pi * 10.0 * 0.050
    expected = 1.0 - (1.0 + omega_t) * math.exp(-omega_t)
    np.testing.assert_allclose(dynamics.position, expected, rtol=1e-9)


def test_unknown_dynamics_is_refused() -> None:
    with pytest.raises(ValueError, match="first_order"):
        TrackingDynamics(SimConfig(dynamics="third_order"), np.zeros(7))


# ---------------------------------------------------------------- sensor
def _sensor(latency_steps=0, offset=0.0, std=0.0, seed=1) -> JointSensor:
    return JointSensor(
        np.zeros(7), latency_steps, np.full(7, offset), np.full(7, std),
        np.random.default_rng(seed),
    )


def test_latency_delays_the_measurement_by_whole_steps() -> None:
    sensor = _sensor(latency_steps=3)
    readings = []
    for k in range(1, 10):
        sensor.measure(np.full(7, float(k)), np.zeros(7))
        readings.append(sensor.position[0])
    assert readings == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


def test_offset_is_added_to_every_measurement() -> None:
    sensor = _sensor(offset=0.01)
    sensor.measure(np.ones(7), np.zeros(7))
    np.testing.assert_allclose(sensor.position, 1.01)


def _noise(seed: int, n: int = 2000) -> np.ndarray:
    sensor = _sensor(std=1e-3, seed=seed)
    samples = np.empty((n, 7))
    for k in range(n):
        sensor.measure(np.zeros(7), np.zeros(7))
        samples[k] = sensor.position
    return samples


def test_seeded_noise_repeats_and_has_the_configured_spread() -> None:
    first, again, other = _noise(5), _noise(5), _noise(6)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    assert np.std(first) == pytest.approx(1e-3, rel=0.05)
    assert abs(np.mean(first)) < 1e-4


def test_a_seeded_arm_run_repeats_exactly() -> None:
    def run() -> np.ndarray:
        sim = _arm(noise_std=(1e-4,) * 7, latency=0.003)
        sim.start_trajectory(_move(sim, HOME + STEP, 0.2))
        return np.array([(sim.step(), sim.measured.copy())[1] for _ in range(300)])

    np.testing.assert_array_equal(run(), run())


# ---------------------------------------------------------------- interpolation
def test_linear_path_interpolates_and_clamps_at_the_end() -> None:
    path = JointPath(
        CheckedTrajectory(np.array([0.0, 2.0]), np.array([np.zeros(7), np.ones(7)]), None)
    )
    position, velocity = np.empty(7), np.empty(7)
    path.sample(0.5, position, velocity)
    np.testing.assert_allclose(position, 0.25)
    np.testing.assert_allclose(velocity, 0.5)
    path.sample(3.0, position, velocity)
    np.testing.assert_allclose(position, 1.0)
    np.testing.assert_allclose(velocity, 0.0)


def test_hermite_path_meets_waypoints_with_their_velocities_in_any_order() -> None:
    times = np.array([0.0, 0.4, 1.0])
    positions = np.array([np.zeros(7), np.full(7, 0.3), np.full(7, 0.5)])
    velocities = np.array([np.zeros(7), np.full(7, 0.6), np.zeros(7)])
    path = JointPath(CheckedTrajectory(times, positions, velocities))
    position, velocity = np.empty(7), np.empty(7)
    for t, q, v in [(0.4, 0.3, 0.6), (0.0, 0.0, 0.0), (1.0 - 1e-12, 0.5, 0.0)]:
        path.sample(t, position, velocity)
        np.testing.assert_allclose(position, q, atol=1e-9)
        np.testing.assert_allclose(velocity, v, atol=1e-9)
    # The velocity is the derivative of the position.
    eps = 1e-6
    before, after = np.empty(7), np.empty(7)
    path.sample(0.7 - eps, before, velocity)
    path.sample(0.7 + eps, after, velocity)
    path.sample(0.7, position, velocity)
    np.testing.assert_allclose(velocity, (after - before) / (2 * eps), rtol=1e-6)


# ---------------------------------------------------------------- arm modes
def test_a_trajectory_ends_at_its_final_point() -> None:
    sim = _arm(goal_tolerance=(1e-6,) * 7)
    sim.start_trajectory(_move(sim, HOME + STEP, 0.2))
    steps = _run(sim)
    assert sim.outcome.code is ErrorCode.SUCCESSFUL
    assert steps > 200
    np.testing.assert_allclose(sim.measured, HOME + STEP, atol=1e-6)
    assert sim.mode is Mode.HOLD


def test_a_delayed_start_holds_until_its_time() -> None:
    sim = _arm()
    sim.start_trajectory(_move(sim, HOME + STEP, 0.1), delay=0.05)
    for _ in range(50):
        sim.step()
    np.testing.assert_allclose(sim.setpoint, HOME)
    assert sim.trajectory_time == pytest.approx(0.0)


def test_lagging_tracking_violates_the_path_tolerance() -> None:
    sim = _arm(time_constant=0.2, path_tolerance=(0.02,) * 7)
    sim.start_trajectory(_move(sim, HOME + STEP, 0.2))
    _run(sim)
    assert sim.outcome.code is ErrorCode.PATH_TOLERANCE_VIOLATED
    assert "left_shoulder" in sim.outcome.message
    assert sim.mode is Mode.HOLD


def test_an_offset_beyond_the_goal_tolerance_fails_after_the_settling_time() -> None:
    sim = _arm(joint_offset=(0.0, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0), goal_tolerance=(0.01,) * 7,
               goal_time_tolerance=0.1)
    sim.start_trajectory(_move(sim, HOME + STEP, 0.1))
    steps = _run(sim)
    assert sim.outcome.code is ErrorCode.GOAL_TOLERANCE_VIOLATED
    assert "left_wrist" in sim.outcome.message
    assert steps == pytest.approx(200, abs=2)


def test_estop_freezes_the_arm_and_refuses_motion_until_reset() -> None:
    sim = _arm(latency=0.0)
    sim.start_trajectory(_move(sim, HOME + STEP, 0.5))
    for _ in range(200):
        sim.step()
    sim.estop()
    held = sim.measured.copy()
    for _ in range(200):
        sim.step()
    assert sim.outcome.code is ErrorCode.ESTOPPED
    np.testing.assert_allclose(sim.measured, held, atol=1e-12)
    assert not sim.servo(HOME)
    with pytest.raises(RuntimeError):
        sim.start_trajectory(_move(sim, HOME, 0.5))
    sim.reset_estop()
    assert sim.servo(HOME)


def test_servo_moves_at_the_velocity_limit_and_the_watchdog_holds() -> None:
    sim = _arm(time_constant=0.0, latency=0.0, servo_timeout=0.05)
    target = HOME + np.array([0.5, 0, 0, 0, 0, 0, 0])
    for _ in range(100):  # 0.1 s at 1 rad/s: 0.1 rad, streamed every step
        sim.servo(target)
        sim.step()
    assert sim.measured[0] - HOME[0] == pytest.approx(0.1, abs=1e-9)
    stopped_at = sim.measured.copy()
    for _ in range(49):  # the last command came before step 100: 50 steps of silence allowed
        sim.step()
    assert not sim.watchdog_tripped
    sim.step()
    assert sim.watchdog_tripped and sim.mode is Mode.HOLD
    for _ in range(100):
        sim.step()
    # Moved at most the remaining timeout's worth of steps, then held.
    assert sim.measured[0] - stopped_at[0] == pytest.approx(0.05, abs=2e-3)


def test_servo_is_ignored_while_a_trajectory_runs() -> None:
    sim = _arm()
    sim.start_trajectory(_move(sim, HOME + STEP, 0.2))
    assert not sim.servo(HOME)
    assert sim.busy
