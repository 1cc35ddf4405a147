"""Test harness: every test run gets a DDS domain of its own, on loopback only.

The domain is claimed with an exclusive lock on a file per domain id, so test runs started in
parallel on one machine never share a domain (and never see each other's nodes); a domain that
already holds a node of this package (one that outlived another launcher) is passed over, and
named in the report header. Everything the tests start inherits ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and ends with the test process, SIGKILL included
(``system.spawn``: a process group and the parent-death signal).
"""

from __future__ import annotations

import fcntl
import inspect
import os
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pytest

DOMAIN_IDS = range(11, 101)
_domain_lock = None
_passed_over: list[str] = []


def _claim_domain_id() -> tuple[int, IO[str]]:
    """Lock the first free domain id holding no node of ours, from a pid-dependent offset; the
    id and the open lock file (closing it frees the id)."""
    from suture_planner.ros.graph import package_nodes_on_domain

    lock_dir = Path(tempfile.gettempdir()) / "suture_planner_test_domains"
    lock_dir.mkdir(exist_ok=True)
    ids = list(DOMAIN_IDS)
    start = os.getpid() % len(ids)
    for domain_id in ids[start:] + ids[:start]:
        handle = open(lock_dir / f"{domain_id}.lock", "w")  # noqa: SIM115 - held for the run
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        found = package_nodes_on_domain(domain_id)
        if found:
            _passed_over.append(f"{domain_id} ({', '.join(found)})")
            handle.close()
            continue
        return domain_id, handle
    raise RuntimeError("no free ROS_DOMAIN_ID for this test run")


def pytest_configure(config: pytest.Config) -> None:
    """Claim this run's domain before any test imports rclpy; under pytest-xdist each worker
    claims one of its own (a worker inherits the controller's environment, so the claim is
    marked with whoever made it)."""
    global _domain_lock
    claimant = os.environ.get("PYTEST_XDIST_WORKER", "controller")
    if os.environ.get("ROS_TEST_DOMAIN_CLAIMED") != claimant:
        domain_id, _domain_lock = _claim_domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
        os.environ["ROS_TEST_DOMAIN_CLAIMED"] = claimant
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``): the tests that share a module- or
    class-scoped fixture (nodes started once for them) stay on one worker, so that it starts
    once; every other test goes to whichever worker is free."""
    for item in items:
        fixtures = getattr(item, "_fixtureinfo", None)
        shared = fixtures is not None and any(
            definition.scope in ("module", "class", "package")
            for definitions in fixtures.name2fixturedefs.values() for definition in definitions)
        if shared:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


@pytest.fixture
def own_domain_id() -> Iterator[int]:
    """A second domain id, locked for one test, for processes that must meet no participant
    of the run's own domain (a node of an earlier test still ending, say)."""
    domain_id, handle = _claim_domain_id()
    try:
        yield domain_id
    finally:
        handle.close()


def pytest_report_header(config: pytest.Config) -> str:
    passed_over = f" (passed over, not empty: {'; '.join(_passed_over)})" if _passed_over else ""
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}{passed_over} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )


def installed_executable(name: str, package: str = "suture_planner") -> Path:
    """The installed executable, where `ros2 run package name` finds it."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is not installed; run 'make setup'")
    return path


class RunningProcess:
    """An executable started as its own OS process, with its output kept for failures."""

    def __init__(self, args: list[str], log_path: Path) -> None:
        self.args = args
        self.log_path = log_path
        from suture_planner.apps.trials.system import spawn

        self._log = open(log_path, "w")  # noqa: SIM115 - closed in stop()
        self.process = spawn(args, stdout=self._log, stderr=subprocess.STDOUT)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self, timeout: float = 10.0, signum: int = 2) -> int:
        """SIGINT (or ``signum``) first, as a terminal would, then SIGKILL; returns the exit
        status."""
        if self.process.poll() is None:
            self.process.send_signal(signum)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, 9)  # its own process group, children included
                self.process.wait()
        self._log.close()
        return self.process.returncode


class ProcessStarter:
    """Starts installed executables (or any command), logging into one folder; stops them all
    at the end, the last started first."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: list[RunningProcess] = []

    def __call__(self, name_or_args: str | list[str], *args: str) -> RunningProcess:
        if isinstance(name_or_args, str):
            command = [str(installed_executable(name_or_args)), *args]
        else:
            command = [*name_or_args, *args]
        log_path = self.log_dir / f"process{len(self.started)}_{Path(command[0]).name}.log"
        running = RunningProcess(command, log_path)
        self.started.append(running)
        return running

    def stop_all(self) -> None:
        for running in reversed(self.started):
            running.stop()


@pytest.fixture
def start_process(tmp_path: Path) -> Iterator[ProcessStarter]:
    """Start processes that live for one test (a test that kills or reconfigures a node)."""
    starter = ProcessStarter(tmp_path)
    yield starter
    starter.stop_all()


@pytest.fixture(scope="module")
def start_module_process(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ProcessStarter]:
    """Start processes that serve every test of a module (nodes the tests only talk to)."""
    starter = ProcessStarter(tmp_path_factory.mktemp("module_processes"))
    yield starter
    starter.stop_all()


class Waited:
    """How a wait ended: true when its condition held in time; false when it gave up, and then
    its repr (what a failed ``assert`` prints) names the condition, where it is written, and
    how long it was waited for, so that a failure under load can be read without a rerun."""

    def __init__(self, held: bool, condition, timeout: float, waited_s: float) -> None:
        self.held, self.condition = held, condition
        self.timeout, self.waited_s = timeout, waited_s

    def __bool__(self) -> bool:
        return self.held

    def __repr__(self) -> str:
        if self.held:
            return f"<held after {self.waited_s:.2f} s>"
        return (f"<gave up after {self.waited_s:.1f} s (timeout {self.timeout:g} s) waiting for "
                f"{describe_condition(self.condition)}>")


def describe_condition(condition) -> str:
    """A condition's source line and place (a lambda), or its qualified name."""
    code = getattr(condition, "__code__", None)
    if code is None:
        return getattr(condition, "__qualname__", repr(condition))
    place = f"{Path(code.co_filename).name}:{code.co_firstlineno}"
    try:
        source = " ".join(inspect.getsource(condition).split())
    except (OSError, TypeError):
        return f"{condition.__qualname__} ({place})"
    return f"`{source[:160]}` ({place})"


class RosSession:
    """An rclpy node with its own context and executor, living in the test process."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def call(self, client, request, timeout: float = 30.0, attempts: int = 3):
        """Call a service and wait for its response (None if none came), asking again when no
        answer comes, as the package's clients do (``ros_env.call_with_retries``)."""
        from suture_planner.ros.ros_env import call_with_retries

        return call_with_retries(client, request, lambda done, seconds: self.spin_until(
            done, timeout=seconds), timeout, attempts)

    def spin_until(self, predicate, timeout: float = 30.0) -> Waited:
        """Spin until predicate() is true or the timeout passes; the answer is true or false as
        the condition held, and says which wait gave up after how long (for ``assert``)."""
        from suture_planner.ros.ros_env import spin_until

        started = time.monotonic()
        held = spin_until(self.executor, predicate, timeout)
        return Waited(held, predicate, timeout, time.monotonic() - started)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def ros() -> Iterator[RosSession]:
    """A node in this test process for talking to the nodes under test over DDS."""
    session = RosSession("test_client")
    try:
        yield session
    finally:
        session.close()


@pytest.fixture(scope="module")
def module_ros() -> Iterator[RosSession]:
    """One client node for a whole module, beside the nodes of ``start_module_process``."""
    session = RosSession("test_module_client")
    try:
        yield session
    finally:
        session.close()
