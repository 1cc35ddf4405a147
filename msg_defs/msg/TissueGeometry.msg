# Tissue geometry of one stitch (SI units).
# Angle between the two tissue surfaces, measured through the tissue, gamma [rad]; in (0, pi]
# (pi = flat).
float64 tissue_angle
# Distance between the desired entry and exit points, l_io [m] (a few mm to cm; > 0.2 m is
# refused as probably millimetres).
float64 entry_exit_distance
# Width of the wound gap, w_w [m]; must be smaller than entry_exit_distance.
float64 wound_width
# Desired needle depth below the wound edges [m]; 0 means entry_exit_distance / 2.
float64 desired_depth
# The suture plane in header.frame_id (empty = the planner's default_frame, raven_base): origin
# at the wound centre on the line between the desired entry and exit points, x toward the entry
# side, z out of the tissue [m].
geometry_msgs/PoseStamped wound_frame
