"""The mock driver's memory settings, chosen before anything heavy is imported.

Some of them can only take effect when the interpreter starts, so the installed
``mock_raven_node`` re-executes itself once with them (:func:`start_driver`) before it imports
rclpy, numpy or Pinocchio: the second start then pays for those imports only once.
"""

from __future__ import annotations

import os
import sys

FASTDDS_PROFILE = "fastdds_driver.xml"
"""In the package's config/: Fast DDS readers that free a sample's buffer once it is taken."""


def memory_environment() -> dict[str, str]:
    """The settings that let the driver give a big goal's memory back (docs/driver.md):

    * ``PYTHONMALLOC=malloc``: rclpy turns a goal into one small Python object per point; with
      the default small-object allocator the pages of a 100,000-point goal (~60 MB) stay with
      the process after the goal is gone, with malloc they go back
      (:func:`raven_bridge.nodes.driver_goals.release_memory`);
    * ``MALLOC_MMAP_THRESHOLD_`` fixed at 128 kB: glibc would raise it after a big array is
      freed, so that the next goal's arrays fragment the heap instead of being unmapped;
    * with Fast DDS, a profile whose readers free each sample (the default pool keeps a buffer
      as big as the largest goal ever received: 8 MB for 100,000 points).
    """
    environment = {"PYTHONMALLOC": "malloc", "MALLOC_MMAP_THRESHOLD_": str(128 * 1024)}
    fastdds = os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") == "rmw_fastrtps_cpp"
    own_profile = any(os.environ.get(name) for name in (
        "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"))
    if fastdds and not own_profile:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            profile = os.path.join(get_package_share_directory("suture_planner"), "config",
                                   FASTDDS_PROFILE)
        except PackageNotFoundError:
            profile = ""
        if os.path.isfile(profile):
            environment.update(FASTRTPS_DEFAULT_PROFILES_FILE=profile,
                               RMW_FASTRTPS_USE_QOS_FROM_XML="1")
    return environment


def own_dds_profile() -> tuple[str, ...]:
    """The variables that select :data:`FASTDDS_PROFILE`, if this process set them: the
    real-time process keeps rmw's own QoS choices (its samples are small)."""
    if os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "").endswith(FASTDDS_PROFILE):
        return "FASTRTPS_DEFAULT_PROFILES_FILE", "RMW_FASTRTPS_USE_QOS_FROM_XML"
    return ()


def reexecute_for_memory() -> None:
    """Re-execute this process once, with the same arguments, under :func:`memory_environment`;
    not when PYTHONMALLOC is already set (set it to ``pymalloc`` to opt out)."""
    if os.environ.get("PYTHONMALLOC") or not sys.argv or not os.path.isfile(sys.argv[0]):
        return
    os.environ.update(memory_environment())
    os.execv(sys.executable, [sys.executable, *sys.argv])  # the same command line


def start_driver() -> int:
    """Entry point of the installed ``mock_raven_node``: the memory settings, then the node."""
    reexecute_for_memory()
    from raven_bridge.nodes.mock_raven_node import main

    return main()
