# Parameters of planner_node (ros2 run suture_planner planner_node --ros-args --params-file
# config/planner.yaml). SI units: m, rad, s. Values that fail validation are rejected with a
# reason (at start-up the node exits with status 2; at run time `ros2 param set` is refused).
planner_node:
  ros__parameters:
    # Needle catalogue: '' = the built-in catalogue (suture_planner/core/data); otherwise a CSV,
    # YAML or JSON file of the needles your hospital stocks (name, shape, arc_length_mm, ...).
    catalog_file: ''
    # Frame of a request whose tissue.wound_frame.header.frame_id is empty, and so of its plan,
    # tip path and markers (nothing is published with an empty frame_id).
    default_frame: raven_base
    # Continuous search domain of the needle diameter d_c [m].
    search.diameter_min: 0.010
    search.diameter_max: 0.077
    # Weights and constraints used when a request sets use_node_defaults = true.
    default_weights.entry_angle: 1.0
    default_weights.entry_error: 1.0
    default_weights.depth: 1.0
    default_weights.symmetry: 1.0
    default_weights.exit_angle: 1.0
    default_weights.exit_error: 1.0
    # Shortest graspable needle length at hand-off, l_ins [m], and tissue clearance h_ti [m].
    default_constraints.min_grasp_length: 0.010
    default_constraints.tissue_clearance: 0.008
    # Needle pose trajectory: largest rotation between samples [rad] (1 degree), nominal
    # needle rotation speed [rad/s], approach/retreat distance [m] and speed [m/s] along the
    # tissue normal, and the dwell of the hand-off between the instruments [s].
    trajectory.angle_step: 0.017453292519943295
    trajectory.angular_speed: 0.17453292519943295
    trajectory.approach_distance: 0.010
    trajectory.approach_speed: 0.005
    trajectory.retreat_distance: 0.010
    trajectory.handoff_dwell: 2.0
    # /plan_wound: joint-limit margins kept by every IK solution of a stitch, on the revolute
    # joints [rad] (5 degrees) and on the insertion [m] (docs/wound.md).
    reach.revolute_margin: 0.08726646259971647
    reach.insertion_margin: 0.005
    # Error model of every plan's prediction (docs/uncertainty.md): standard deviations of
    # zero-mean Gaussian errors, SI (m, rad; joints in arm joint order, rad and m). Tissue
    # measurement: tissue angle [rad], entry-exit distance [m], wound width [m], wound frame
    # position along each suture-plane axis [m] and rotation about the needle axis [rad].
    error_model.tissue_angle_std: 0.03490658503988659
    error_model.entry_exit_distance_std: 0.0003
    error_model.wound_width_std: 0.0002
    error_model.wound_position_std: 0.0003
    error_model.wound_rotation_std: 0.017453292519943295
    # Needle in the jaw: grasp position along the needle [m], needle angle in the jaw [rad].
    error_model.grasp_position_std: 0.0005
    error_model.grasp_angle_std: 0.03490658503988659
    # Robot: constant joint offsets and sensor noise, as the mock driver injects
    # (raven_bridge/robot/joint_errors.py).
    error_model.joint_offset_std: [3.0e-3, 3.0e-3, 3.0e-4, 3.0e-3, 3.0e-3, 0.0, 0.0]
    error_model.joint_noise_std: [2.0e-4, 2.0e-4, 2.0e-5, 2.0e-4, 2.0e-4, 2.0e-4, 2.0e-4]
    # Probability of success a robust request asks for when its min_success is 0.
    error_model.min_success: 0.95
