# A curved wound: an arc of 30 mm radius and 26 mm length in the tissue plane, with 5 stitches
# 5 mm apart, inside the Raven II's workspace (SI units; keys in docs/wound.md). Its middle
# point is 2 cm forward (+x) of the work cell's default wound pose
# (suture_planner/core/workcell.py), where it is tangent to that pose's y axis; the line bends
# toward the pose's x axis (the right arm), so the outer stitch frames turn by 19 degrees about
# the normal. The tissue is the paper's case at every stitch; 17 points sample the arc.
# Use: suture-plan --wound config/wound_curved.yaml, or suture_trials --wound ...
frame_id: raven_base
points:
  - [0.058583, -0.002773, -0.124676]
  - [0.059936, -0.002131, -0.125307]
  - [0.061318, -0.001570, -0.125952]
  - [0.062726, -0.001094, -0.126608]
  - [0.064155, -0.000701, -0.127274]
  - [0.065601, -0.000395, -0.127949]
  - [0.067060, -0.000176, -0.128629]
  - [0.068528, -0.000044, -0.129314]
  - [0.070000, 0.000000, -0.130000]
  - [0.071472, -0.000044, -0.130686]
  - [0.072940, -0.000176, -0.131371]
  - [0.074399, -0.000395, -0.132051]
  - [0.075845, -0.000701, -0.132726]
  - [0.077274, -0.001094, -0.133392]
  - [0.078682, -0.001570, -0.134048]
  - [0.080064, -0.002131, -0.134693]
  - [0.081417, -0.002773, -0.135324]
normal: [0.422618, 0.0, 0.906308]
tissue_angle: 2.5132741228718345    # 4 pi / 5 rad (144 degrees)
entry_exit_distance: 0.016          # l_io [m]
wound_width: 0.0055                 # w_w [m]
count: 5                            # stitches, equally spaced between the margins
end_margin: 0.003                   # [m] free at each end
