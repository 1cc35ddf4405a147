"""Two hosts: planner_node and suture_console in two Linux network namespaces.

The namespaces stand for two machines joined by a cable: a veth pair, one end in each, with
addresses 10.231.N.1/30 and 10.231.N.2/30 and no route anywhere else. The test shows what the
README's Networking section says: with the LOCALHOST default and ROS_STATIC_PEERS naming the
other host, the console gets its plan over the cable; with the default alone it cannot see the
planner; and tcpdump on this machine's own interfaces sees none of that DDS traffic. It needs
root (or CAP_NET_ADMIN) and the ``ip`` and ``tcpdump`` tools, and skips, saying why, without.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from test.conftest import installed_executable

CAP_NET_ADMIN = 12
COMMAND_TIMEOUT_S = 20
CONSOLE_TIMEOUT_S = 30  # the console's own --timeout when it should find the planner
UNSEEN_TIMEOUT_S = 8  # ... and when it should not
CANARY_PORT = 9  # udp "discard": a datagram here shows tcpdump is really capturing


def missing_requirement() -> str | None:
    """Why the test cannot run here, or None."""
    status = Path("/proc/self/status").read_text()
    capabilities = int(next(line.split()[1] for line in status.splitlines()
                            if line.startswith("CapEff:")), 16)
    if not capabilities >> CAP_NET_ADMIN & 1:
        return "needs root or CAP_NET_ADMIN to create network namespaces"
    for tool, package in (("ip", "iproute2"), ("tcpdump", "tcpdump")):
        if shutil.which(tool) is None:
            return f"needs the {tool!r} tool (apt-get install {package})"
    return None


def run(*command: str) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S,
                          check=True)


@dataclass
class Hosts:
    """Two namespaces ``planner`` and ``console`` joined by a veth pair."""

    planner: str
    console: str
    planner_ip: str
    console_ip: str
    interface: str  # the planner's end of the veth pair
    domain_id: int  # theirs alone: no participant of the test run's own domain counts as a leak

    def environment(self, peer: str | None) -> dict[str, str]:
        """The product's environment (LOCALHOST default), naming ``peer`` if given."""
        environ = {k: v for k, v in os.environ.items()
                   if k not in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")}
        environ["ROS_DOMAIN_ID"] = str(self.domain_id)
        if peer:
            environ["ROS_STATIC_PEERS"] = peer
        return environ

    def start(self, namespace: str, command: list[str], peer: str | None,
              log: Path) -> subprocess.Popen:
        with open(log, "w") as output:
            return subprocess.Popen(["ip", "netns", "exec", namespace, *command],
                                    stdout=output, stderr=subprocess.STDOUT,
                                    env=self.environment(peer))


@pytest.fixture
def hosts(own_domain_id: int) -> Iterator[Hosts]:
    reason = missing_requirement()
    if reason:
        pytest.skip(reason)
    tag = f"{os.getpid() % 10000}"
    subnet = f"10.231.{os.getpid() % 250}"
    made = Hosts(f"sp{tag}planner", f"sp{tag}console", f"{subnet}.1", f"{subnet}.2",
                 f"sp{tag}a", own_domain_id)
    try:
        run("ip", "netns", "add", made.planner)
    except subprocess.CalledProcessError as error:
        pytest.skip(f"cannot create a network namespace here: {error.stderr.strip()}")
    try:
        run("ip", "netns", "add", made.console)
        run("ip", "link", "add", made.interface, "netns", made.planner, "type", "veth",
            "peer", "name", f"sp{tag}b", "netns", made.console)
        for namespace, interface, address in ((made.planner, made.interface, made.planner_ip),
                                              (made.console, f"sp{tag}b", made.console_ip)):
            run("ip", "-n", namespace, "addr", "add", f"{address}/30", "dev", interface)
            run("ip", "-n", namespace, "link", "set", interface, "up")
            run("ip", "-n", namespace, "link", "set", "lo", "up")
        yield made
    finally:  # deleting a namespace deletes its end of the veth pair, and so the pair
        for namespace in (made.planner, made.console):
            subprocess.run(["ip", "netns", "del", namespace], capture_output=True,
                           timeout=COMMAND_TIMEOUT_S)


class Capture:
    """tcpdump on some interfaces for the life of a ``with`` block; ``packets`` after it."""

    def __init__(self, command: list[str], log: Path) -> None:
        self.command, self.log = command, log
        self.packets: list[str] = []

    def __enter__(self) -> Capture:
        self._output = open(self.log, "w")  # closed in __exit__
        self.process = subprocess.Popen([*self.command, "-n", "-l", "--immediate-mode"],
                                        stdout=self._output, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + COMMAND_TIMEOUT_S
        while "listening on" not in self.log.read_text() and time.monotonic() < deadline:
            assert self.process.poll() is None, self.log.read_text()
            time.sleep(0.1)
        return self

    def __exit__(self, *exc) -> None:
        time.sleep(0.5)  # the last packets reach the log
        self.process.terminate()
        self.process.wait(COMMAND_TIMEOUT_S)
        self._output.close()
        self.packets = [line for line in self.log.read_text().splitlines()
                        if " IP " in line or " IP6 " in line]


def rtps_ports(domain_id: int) -> tuple[int, int]:
    """The UDP ports DDS (RTPS) uses for ``domain_id``: port base 7400 + 250 per domain."""
    first = 7400 + 250 * domain_id
    return first, first + 249


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(2)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def console_run(hosts: Hosts, peer: str | None, timeout_s: float, tmp_path: Path
                ) -> subprocess.CompletedProcess:
    command = ["ip", "netns", "exec", hosts.console, str(installed_executable("suture_console")),
               "--timeout", str(timeout_s)]
    return subprocess.run(command, capture_output=True, text=True, timeout=3 * timeout_s + 30,
                          env=hosts.environment(peer), cwd=tmp_path)


def wait_until_serving(planner: subprocess.Popen, log: Path, timeout: float = 60.0) -> None:
    """Wait for planner_node's "serving" line, so that the console's wait measures discovery
    only, not the node's start-up on a loaded machine."""
    deadline = time.monotonic() + timeout
    while "serving /plan_suture" not in log.read_text() and time.monotonic() < deadline:
        assert planner.poll() is None, log.read_text()
        time.sleep(0.2)
    assert "serving /plan_suture" in log.read_text(), log.read_text()


def test_static_peers_reach_the_other_host_and_nothing_reaches_this_machine(hosts, tmp_path):
    low, high = rtps_ports(hosts.domain_id)
    host_filter = (f"host {hosts.planner_ip} or host {hosts.console_ip} "
                   f"or udp portrange {low}-{high} or udp port {CANARY_PORT}")
    planner = hosts.start(hosts.planner, [str(installed_executable("planner_node"))],
                          hosts.console_ip, tmp_path / "planner_node.log")
    try:
        wait_until_serving(planner, tmp_path / "planner_node.log")
        with Capture(["tcpdump", "-i", "any", host_filter], tmp_path / "host.pcap.txt") as host, \
                Capture(["ip", "netns", "exec", hosts.planner, "tcpdump", "-i",
                         hosts.interface, f"udp portrange {low}-{high}"],
                        tmp_path / "cable.pcap.txt") as cable:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as canary:
                canary.sendto(b"canary", ("127.0.0.1", CANARY_PORT))
            answered = console_run(hosts, hosts.planner_ip, CONSOLE_TIMEOUT_S, tmp_path)
        assert answered.returncode == 0, (answered.stdout, answered.stderr,
                                          (tmp_path / "planner_node.log").read_text())
        assert "Ethicon CTX" in answered.stdout
        assert cable.packets, "no DDS traffic crossed the veth pair"
        assert any(f".{CANARY_PORT}:" in line for line in host.packets), \
            "tcpdump on this machine did not see the canary: it captured nothing"
        leaked = [line for line in host.packets if f".{CANARY_PORT}:" not in line]
        assert not leaked, leaked[:5]
    finally:
        stop(planner)


def test_the_localhost_default_alone_does_not_see_the_other_host(hosts, tmp_path):
    planner = hosts.start(hosts.planner, [str(installed_executable("planner_node"))], None,
                          tmp_path / "planner_node.log")
    log = tmp_path / "planner_node.log"
    try:
        wait_until_serving(planner, log)
        unseen = console_run(hosts, None, UNSEEN_TIMEOUT_S, tmp_path)
        assert planner.poll() is None, log.read_text()
        assert unseen.returncode == 3, (unseen.stdout, unseen.stderr)
        assert "no /plan_suture service" in unseen.stderr
    finally:
        stop(planner)
