"""The planner's science, free of ROS: model, optimiser, catalogue, trajectory, measurement.

Modules here import only each other (and raven_bridge.robot); see docs/architecture.md.
"""
