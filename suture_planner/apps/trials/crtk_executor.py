"""``suture_trials --executor crtk``: a trial's joint trajectories run on any CRTK arm.

Only CRTK topics are used (docs/crtk.md), so a real Raven II or a dVRK PSM can take the mock's
place: a move to the start is one ``move_jp`` per arm, waited on until the arm was busy and is
idle again; the stitch is streamed with ``servo_jp`` at :data:`STREAM_RATE`, each command the
trajectory's interpolation (cubic Hermite through its samples, as the driver's own trajectory
execution) at the current time, both arms on one clock. That clock follows the wall clock but
advances at most :data:`MAX_TICK` periods per command: a stream the machine delays slows the
stitch down instead of jumping ahead. Meanwhile the executor watches:

* ``operating_state``: DISABLED or FAULT stops the trial with the reason; PAUSED stops the clock
  (nothing is sent) until the arm is ENABLED again, then the stream goes on from where it was;
* the end: a ``move_jp`` to each trajectory's last point, so that the arms end exactly there
  even when the last commands were lost;
* ``measured_js``: the tracking error, per joint the distance of the measurement from the span
  of the commands sent in the :data:`TRACKING_WINDOW` before it, must stay within the bound the
  caller gives (the trial runner: the driver's path tolerance plus the trial's constant joint
  errors); past it, the trial stops naming the joint and the error;
* ``setpoint_js``: the clock waits while the next command would run further ahead of an arm's
  last reported setpoint than the caller's ``lead`` (the trial runner: 0.8 of the driver's
  servo step limit). An arm whose driver stalls, or drops commands from its queue, stops
  reporting progress, so the stream holds (resending its last command) instead of sending a
  command the driver must refuse as too far a step; a hold longer than :data:`HOLD_TIMEOUT`
  stops the trial.

Before anything moves, each arm's joint names (its measured_js) must be the IK model's.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from raven_bridge.robot.simulation import JointPath
from raven_bridge.robot.trajectory_checks import CheckedTrajectory
from suture_planner.apps.trials.outcome import TrialFailedError
from suture_planner.ros import conversions
from suture_planner.ros.crtk_client import CrtkArmClient

STREAM_RATE = 100.0
"""servo_jp commands per second and arm."""
MAX_TICK = 1.5
"""The trajectory's clock advances at most this many periods between two commands: a stream
delayed by a busy machine slows down instead of jumping ahead of the arm."""
TRACKING_WINDOW = 1.0
"""The measured joints are compared with the commands sent this long (s) before the
measurement: the arm's own lag (the mock: 2 ms latency, a 5 ms time constant) and the delivery
of the commands and the driver's own pauses on a loaded machine (0.1-0.5 s seen here) stay
within it."""
HOLD_TIMEOUT = 2.0
"""The stream stops when an arm's setpoint has held it back this long (s) without a break."""
MOVE_TIMEOUT_MARGIN = 30.0
"""A move_jp may take this long (s) beyond its own duration estimate."""


def joint_path(trajectory: JointTrajectory) -> JointPath:
    """The interpolation of a joint trajectory message (arm joint order as the message's)."""
    times = np.array([conversions.seconds(p.time_from_start) for p in trajectory.points])
    positions = np.array([list(p.positions) for p in trajectory.points], dtype=float)
    velocities = (np.array([list(p.velocities) for p in trajectory.points], dtype=float)
                  if all(len(p.velocities) == positions.shape[1] for p in trajectory.points)
                  else None)
    return JointPath(CheckedTrajectory(times - times[0], positions, velocities))


def check_joint_names(arm: str, client: CrtkArmClient, names: list[str]) -> None:
    """Refuse an arm whose joints are not the IK model's, naming both lists."""
    measured = client.joint_names
    if sorted(measured) != sorted(names):
        raise TrialFailedError(f"the {arm} arm's joints {measured} are not the IK model's "
                               f"{list(names)}")


def _check_state(arm: str, client: CrtkArmClient, what: str) -> bool:
    """False while the arm is PAUSED; raises on DISABLED or FAULT."""
    state = client.state.state if client.state is not None else "unknown"
    if state in ("DISABLED", "FAULT"):
        raise TrialFailedError(f"{what}: the {arm} arm became {state}")
    return state == "ENABLED"


def move_arms(clients: dict[str, CrtkArmClient], goals: dict[str, JointTrajectory],
              what: str) -> None:
    """move_jp of each arm to its trajectory's last point, one after the other."""
    for arm, trajectory in goals.items():
        check_joint_names(arm, clients[arm], list(trajectory.joint_names))
        duration = conversions.seconds(trajectory.points[-1].time_from_start)
        result = clients[arm].move_jp(trajectory.joint_names,
                                      np.array(trajectory.points[-1].positions),
                                      duration + MOVE_TIMEOUT_MARGIN)
        if not result.ok:
            raise TrialFailedError(f"{what}: {result.reason}")


def stream_arms(clients: dict[str, CrtkArmClient], trajectories: dict[str, JointTrajectory],
                what: str, bound: dict[str, np.ndarray],
                wait: Callable[[Callable[[], bool], float], bool],
                on_progress: Callable[[float], None] = lambda fraction: None,
                lead: dict[str, np.ndarray] | None = None) -> float:
    """Stream every arm's trajectory with servo_jp on one clock; see the module doc. The
    seconds the clock was held back by an arm's setpoint (``lead``; None: never held)."""
    for arm, trajectory in trajectories.items():
        check_joint_names(arm, clients[arm], list(trajectory.joint_names))
    paths = {arm: joint_path(t) for arm, t in trajectories.items()}
    trackers = {arm: Tracker(arm, list(t.joint_names), bound[arm])
                for arm, t in trajectories.items()}
    duration = max(path.duration for path in paths.values())
    period = 1.0 / STREAM_RATE
    elapsed, last, held, held_since = 0.0, time.monotonic(), 0.0, None
    while elapsed <= duration + period:
        now = time.monotonic()
        if all(_check_state(arm, clients[arm], what) for arm in paths):
            tick = min(now - last, MAX_TICK * period)
            lagging = [arm for arm, path in paths.items() if lead is not None and not
                       _within_lead(clients[arm], trackers[arm].names,
                                    _sample(path, elapsed + tick), lead[arm])]
            if lagging:
                held += tick
                held_since = now if held_since is None else held_since
                if now - held_since > HOLD_TIMEOUT:
                    raise TrialFailedError(
                        f"{what}: the {lagging[0]} arm's setpoint_js stayed further than "
                        f"{np.round(lead[lagging[0]], 4).tolist()} behind its commands for "
                        f"{HOLD_TIMEOUT:g} s")
            else:
                elapsed += tick
                held_since = None
            for arm, path in paths.items():
                command = _sample(path, elapsed)
                clients[arm].servo_jp(trackers[arm].names, command)
                trackers[arm].sent(time.time(), command)
                trackers[arm].check(clients[arm].measured, what)
            on_progress(min(elapsed / duration, 1.0) if duration else 1.0)
        else:
            held_since = None  # a pause is not a stall
        last = now
        deadline = now + period
        wait(lambda d=deadline: time.monotonic() >= d, period + 1.0)
    # Commands lost on the way (stale, or held by the watchdog during a stall) must not leave
    # an arm short of the end: a move_jp takes each one the rest of the way (at once if there).
    move_arms(clients, trajectories, what)
    return held


def _within_lead(client: CrtkArmClient, names: list[str], command: np.ndarray,
                 lead: np.ndarray) -> bool:
    """Whether ``command`` is within ``lead`` of the arm's last setpoint_js, per joint (its
    measured_js before a setpoint arrives)."""
    reported = client.setpoint if client.setpoint is not None else client.measured
    if reported is None:
        return False
    by_name = dict(zip(reported.name, reported.position, strict=True))
    setpoint = np.array([by_name[name] for name in names])
    return bool(np.all(np.abs(command - setpoint) <= lead))


def _sample(path: JointPath, t: float) -> np.ndarray:
    position, velocity = np.zeros_like(path.final), np.zeros_like(path.final)
    path.sample(min(t, path.duration), position, velocity)
    return position


class Tracker:
    """The commands sent to one arm, and its tracking error against them."""

    def __init__(self, arm: str, names: list[str], bound: np.ndarray) -> None:
        self.arm, self.names, self.bound = arm, names, np.asarray(bound, dtype=float)
        self._sent: deque[tuple[float, np.ndarray]] = deque()

    def sent(self, at: float, command: np.ndarray) -> None:
        self._sent.append((at, command))

    def check(self, measured: JointState | None, what: str) -> None:
        """Raise when ``measured`` is further than the bound, on some joint, from all the
        commands sent in the TRACKING_WINDOW before that measurement (from the last one sent
        before it if none was)."""
        if measured is None:
            return
        stamp = measured.header.stamp.sec + 1e-9 * measured.header.stamp.nanosec
        while len(self._sent) > 1 and self._sent[1][0] <= stamp - TRACKING_WINDOW:
            self._sent.popleft()
        window = [command for sent_at, command in self._sent if sent_at <= stamp]
        if not window:
            return
        commands = np.array(window)
        by_name = dict(zip(measured.name, measured.position, strict=True))
        actual = np.array([by_name[name] for name in self.names])
        error = np.maximum(np.maximum(commands.min(axis=0) - actual,
                                      actual - commands.max(axis=0)), 0.0)
        over = error > self.bound
        if np.any(over):
            j = int(np.argmax(over))
            raise TrialFailedError(
                f"{what}: the {self.arm} arm's {self.names[j]} is {error[j]:.4g} from its "
                f"commands of the last {TRACKING_WINDOW:g} s (tracking bound "
                f"{self.bound[j]:.4g})")
