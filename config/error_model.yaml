# Error model of the plan prediction (suture_planner/core/error_model.py; docs/uncertainty.md).
# Model units: mm and rad; the joint arrays keep the robot's units (rad, insertion in m), in arm
# joint order [shoulder, elbow, ins, roll, wrist, jaw1, jaw2]. Every value is the standard
# deviation of a zero-mean Gaussian error (>= 0). The values below are the defaults.
# Use: suture-plan --error-model config/error_model.yaml (planner_node: error_model.* parameters,
# in SI, config/planner.yaml).
error_model:
  # Tissue measurement (assumptions of this package, not measured figures)
  tissue_angle_std: 0.03490658503988659     # gamma, rad (2 degrees)
  entry_exit_distance_std: 0.3              # l_io, mm
  wound_width_std: 0.2                      # w_w, mm
  wound_position_std: 0.3                   # wound frame origin, along each suture-plane axis, mm
  wound_rotation_std: 0.017453292519943295  # wound frame about the needle axis, rad (1 degree)
  # Needle in the jaw (assumptions)
  grasp_position_std: 0.5                   # grasp point along the needle (arc length), mm
  grasp_angle_std: 0.03490658503988659      # needle angle in the jaw, in its plane, rad (2 deg)
  # Robot: what the mock driver injects (raven_bridge/robot/joint_errors.py, the one source)
  joint_offset_std: [3.0e-3, 3.0e-3, 3.0e-4, 3.0e-3, 3.0e-3, 0.0, 0.0]   # constant, per trial
  joint_noise_std: [2.0e-4, 2.0e-4, 2.0e-5, 2.0e-4, 2.0e-4, 2.0e-4, 2.0e-4]  # sensor noise
