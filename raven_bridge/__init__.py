"""Raven II: its ROS-free science (``raven_bridge.robot``) and its nodes (``raven_bridge.nodes``).

Import the pieces from their modules (``raven_bridge.robot.kinematics.RavenArm``,
``raven_bridge.robot.timing.time_parameterize``); this package init stays light on purpose.
The kinematic facts used throughout (modified DH tables, joint order, offsets, limits, the grasp
mapping) are set out with their sources in docs/raven2.md.
"""
