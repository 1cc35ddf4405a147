"""suture_bringup: planner_node, raven_ik_node and mock_raven_node, started together.

By default the three nodes are composed in this one process on a multi-threaded executor;
``--separate`` starts each as its own process instead (as launch/suture.launch.py does on a
full ROS 2 install). ``--ros-args`` (e.g. ``--params-file``) go to every node. Ctrl-C stops all.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Sequence

from suture_planner.ros.ros_env import (
    argument_parser,
    ensure_localhost_discovery,
    interrupt_on_sigterm,
)

NODES = ("planner_node", "raven_ik_node", "mock_raven_node")


def run_composed(ros_arguments: Sequence[str]) -> int:
    """All three nodes in this process; the driver's 1 kHz loop keeps its own thread."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from raven_bridge.nodes.ik_node import RavenIKNode
    from raven_bridge.nodes.mock_raven_node import MockRavenNode
    from suture_planner.ros.planner_node import PlannerNode

    # As in mock_raven_node: on Ctrl-C the driver loop stops before the context goes.
    rclpy.init(args=["suture_bringup", *ros_arguments],
               signal_handler_options=SignalHandlerOptions.NO)
    interrupt_on_sigterm()  # SIGTERM ends it like Ctrl-C: driver loop stopped, arms held
    nodes, executor, driver = [], None, None
    try:  # a Ctrl-C or SIGTERM while the nodes are still being made ends it cleanly too
        nodes += [PlannerNode(), RavenIKNode()]
        driver = MockRavenNode()  # its real-time process is closed below whatever happens
        nodes.append(driver)
        executor = MultiThreadedExecutor(num_threads=4)
        for node in nodes:
            executor.add_node(node)
        driver.start()
        while rclpy.ok():  # short turns, so that Ctrl-C (KeyboardInterrupt) gets through
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if driver is not None:
            driver.stop()
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_separate(ros_arguments: Sequence[str]) -> int:
    """Each node as its own process, stopped together on Ctrl-C or when one of them exits."""
    from suture_planner.apps.trials.system import start_node, stop_all

    processes = [start_node(name, None, extra_arguments=ros_arguments) for name in NODES]
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    try:
        while not stop and all(p.running() for p in processes):
            time.sleep(0.2)
    finally:
        codes = stop_all(processes)
    failed = [p.name for p, code in zip(processes, codes, strict=True) if code not in (0, -2)]
    if failed and not stop:
        print(f"suture_bringup: {', '.join(failed)} stopped; stopped the others",
              file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ensure_localhost_discovery()
    ros_arguments = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    own = argv[:len(argv) - len(ros_arguments)]
    parser = argument_parser("suture_bringup", __doc__.split("\n\n")[0])
    parser.add_argument("--separate", action="store_true",
                        help="one process per node instead of one process for all")
    args = parser.parse_args(own)
    return run_separate(ros_arguments) if args.separate else run_composed(ros_arguments)


if __name__ == "__main__":
    sys.exit(main())
