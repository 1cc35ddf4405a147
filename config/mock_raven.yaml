# mock_raven_node: simulated Raven II driver (raven_bridge/nodes/mock_raven_node.py).
# Use: mock_raven_node --ros-args --params-file config/mock_raven.yaml
# The values below are the node's defaults. Per-joint arrays are in arm joint order:
# [shoulder, elbow, ins, roll, wrist, jaw1, jaw2]; units rad and m (insertion), s, Hz.
# start_tolerance, max_goal_points, servo_timeout and servo_step_limit apply live
# (ros2 param set); every other parameter is read-only (a change is refused).
mock_raven_node:
  ros__parameters:
    arms: [left, right]        # arms to simulate; each gets <arm>/... topics and action
    crtk_namespaces: [""]      # CRTK topics of each arm under /<name>/; [""] = the arm names;
                               # the Raven II crtk branch's: [arm1, arm2] (docs/crtk.md)
    grasp_namespace: jaw       # each arm's grasp device: /<arm>/jaw/...; the Raven's: grasp1
    start_ready: false         # true: arms start ENABLED and homed (else send enable, home)
    seed: 0                    # noise seed; same seed + same commands -> same samples

    # Timing
    sim_rate: 1000.0           # simulation loop, Hz (own thread, absolute deadlines)
    publish_rate: 1000.0       # <arm>/measured_js, Hz (a divisor of sim_rate)
    state_rate: 100.0          # <arm>/setpoint_js, <arm>/measured_cp, /joint_states, Hz
    feedback_rate: 50.0        # ExecuteTrajectory feedback, Hz

    # Tracking dynamics of every joint towards its setpoint (exact zero-order-hold steps)
    dynamics: first_order      # first_order | second_order
    time_constant: 0.01        # first_order: lag time constant, s (0 = ideal tracking)
    bandwidth: 20.0            # second_order: natural frequency, Hz
    damping_ratio: 1.0         # second_order: damping ratio

    # Sensor: measured = true position `latency` ago + joint_offset + N(0, noise_std)
    latency: 0.002             # measurement delay, s (rounded to whole sim steps)
    noise_std: [2.0e-4, 2.0e-4, 2.0e-5, 2.0e-4, 2.0e-4, 2.0e-4, 2.0e-4]
    left:
      joint_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # constant joint error (cables)
    right:
      joint_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    # Trajectory execution (checked on the measured joints; 0 = joint not checked)
    path_tolerance: [0.1, 0.1, 0.01, 0.2, 0.2, 0.2, 0.2]      # |measured - desired| moving
    goal_tolerance: [0.01, 0.01, 0.001, 0.02, 0.02, 0.02, 0.02]  # |measured - final| at end
    goal_time_tolerance: 0.5   # time after the end to settle within goal_tolerance, s
    start_tolerance: 0.01      # a point at time_from_start 0 must be this close to the setpoint
    max_goal_points: 20000     # a goal with more points is rejected in the goal callback

    # Streaming (<arm>/servo_jp): targets approached at the joint velocity limits. A command is
    # refused (reason on /diagnostics) if stale, in the future, sent before the last e-stop or
    # reset, incomplete, not finite, outside the limits, or a step over servo_step_limit.
    servo_timeout: 0.1         # older commands refused; none for this long -> hold, s
    servo_step_limit: [0.05, 0.05, 0.005, 0.05, 0.05, 0.05, 0.05]  # per command, rad (ins m)
