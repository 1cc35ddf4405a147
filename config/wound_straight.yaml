# A straight 24 mm wound with 4 stitches 6 mm apart, inside the Raven II's workspace (SI units;
# keys in docs/wound.md). The line runs through the work cell's default wound pose
# (suture_planner/core/workcell.py: 5 cm forward of and 13 cm below the remote centres of
# motion) along that pose's y axis, 25 degrees below the horizontal; the tissue faces up and
# forward (the pose's z axis). The tissue is the paper's case at every stitch.
# Use: suture-plan --wound config/wound_straight.yaml, or suture_trials --wound ...
frame_id: raven_base
points:
  - [0.039124, 0.0, -0.124929]
  - [0.060876, 0.0, -0.135071]
normal: [0.422618, 0.0, 0.906308]
tissue_angle: 2.5132741228718345    # 4 pi / 5 rad (144 degrees)
entry_exit_distance: 0.016          # l_io [m]
wound_width: 0.0055                 # w_w [m]
spacing: 0.006                      # [m] between stitches along the line
end_margin: 0.003                   # [m] free at each end
