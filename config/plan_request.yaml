# A ready suture_msgs/srv/PlanSuture request: the paper's stitch (Aghajani Pedram et al. 2017)
# at the work cell's default wound pose (suture_planner/core/workcell.py). SI units: m, rad.
#   ros2 service call /plan_suture suture_msgs/srv/PlanSuture "$(cat config/plan_request.yaml)"
tissue:
  tissue_angle: 2.5132741228718345   # gamma = 4 pi / 5 rad (144 degrees)
  entry_exit_distance: 0.016         # l_io [m]
  wound_width: 0.0055                # w_w [m]
  desired_depth: 0.0                 # [m]; 0 = l_io / 2
  wound_frame:
    header:
      frame_id: raven_base           # '' also means the planner's default_frame, raven_base
    pose:
      position: {x: 0.05, y: 0.0, z: -0.13}
      orientation: {x: 0.15304591873303094, y: -0.15304591873303094, z: 0.6903455270798549,
                    w: -0.6903455270798549}
weights: {entry_angle: 1.0, entry_error: 1.0, depth: 1.0, symmetry: 1.0, exit_angle: 1.0,
          exit_error: 1.0}
constraints:
  min_grasp_length: 0.010            # l_ins [m]
  tissue_clearance: 0.008            # h_ti [m]
use_node_defaults: false             # true: the node's default_weights/default_constraints
mode: 0                              # 0 = MODE_CATALOG, 1 = MODE_CONTINUOUS
needle_names: []                     # empty = the whole catalogue
