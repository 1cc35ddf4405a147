"""Which nodes of this package a DDS domain already holds, before we start our own.

Two planner_nodes, or two mock drivers, on one domain both answer: a client gets two answers,
or an action goal is accepted by a driver that nobody watches. The trial runner and the test
fixtures look at the domain first (discovery takes a moment on loopback, so they listen for
``wait_s``) and refuse, or move to another domain, naming what they found.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

#: Node names used by the executables of this package (a recorder adds a suffix).
PACKAGE_NODES = ("planner_node", "raven_ik_node", "mock_raven_node", "suture_trials",
                 "suture_console", "suture_recorder", "suture_replay", "suture_trials_recorder")
DISCOVERY_WAIT_S = 1.5


def package_nodes(names: Iterable[str]) -> list[str]:
    """The names (``/namespace/name``) among ``names`` that belong to this package's nodes."""
    return sorted(name for name in names
                  if name.rsplit("/", 1)[-1].startswith(PACKAGE_NODES))


def nodes_seen(node, wait_s: float = DISCOVERY_WAIT_S) -> list[str]:
    """Every other node that ``node`` discovers within ``wait_s`` (``/namespace/name``)."""
    own = _full_name(node.get_name(), node.get_namespace())
    seen: set[str] = set()
    deadline = time.monotonic() + wait_s
    while True:
        seen |= {_full_name(name, namespace)
                 for name, namespace in node.get_node_names_and_namespaces()}
        if time.monotonic() >= deadline:
            break
        time.sleep(0.1)
    return sorted(seen - {own})


def package_nodes_on_domain(domain_id: int, wait_s: float = DISCOVERY_WAIT_S) -> list[str]:
    """This package's nodes on ``domain_id``, seen from a short-lived node of our own."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("suture_domain_check", context=context,
                                 start_parameter_services=False)
        try:
            return package_nodes(nodes_seen(node, wait_s))
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def _full_name(name: str, namespace: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"
