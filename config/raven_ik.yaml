# Parameters of raven_ik_node (ros2 run suture_planner raven_ik_node --ros-args --params-file
# config/raven_ik.yaml). SI units: m, rad. Invalid values are refused with a reason.
raven_ik_node:
  ros__parameters:
    # Arm that drives the needle until the hand-off ("left" = gold, "right" = green); a request
    # may override it.
    driver_arm: right
    # Frame the needle trajectory must be expressed in (no tf lookup is done).
    robot_frame: raven_base
    # Pose of each arm's base (its remote centre of motion, DH frame 0) in robot_frame as
    # [x, y, z, qx, qy, qz, qw]; [0.0] keeps the URDF default (0.1486 m apart, left at +y).
    left.base_pose: [0.0]
    right.base_pose: [0.0]
    # Pose of the trajectory's grasp frame in the jaws' needle_grasp frame (URDF
    # <arm>_needle_grasp, 10 mm along the jaw bisector) as [x, y, z, qx, qy, qz, qw].
    grasp_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    # Jaw opening jaw1 + jaw2 [rad] while holding the needle and while not.
    grasp_opening: 0.17453292519943295
    release_opening: 0.6981317007977318
    # Largest solved joint step between two samples [rad, insertion m], arm joint order
    # [shoulder, elbow, ins, roll, wrist, jaw1, jaw2] (jaws: the grasp yaw); a larger one is
    # refused (the default is the driver's servo_step_limit).
    max_joint_step: [0.05, 0.05, 0.005, 0.05, 0.05, 0.05, 0.05]
