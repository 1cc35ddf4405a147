# A wound on the tissue surface and the layout of its stitches (SI units); docs/wound.md.
# header.frame_id: the frame of the points and normals; empty = raven_base (the robot base).
std_msgs/Header header
# The wound line on the tissue surface: a polyline of at least 2 points [m].
geometry_msgs/Point[] points
# The tissue's outward normal (any length > 0): one vector, or one per point.
geometry_msgs/Vector3[] normal
# Angle between the two tissue surfaces through the tissue [rad], in (0, pi]; one value or one
# per point, interpolated along the line.
float64[] tissue_angle
# Distance between the desired entry and exit points, l_io [m]; one value or one per point.
float64[] entry_exit_distance
# Width of the wound gap, w_w [m]; one value or one per point.
float64[] wound_width
# Stitch layout: the arc length between stitches [m] (> 0), or 0 to place `count` stitches.
float64 spacing
# Number of stitches, equally spaced between the margins; 0 = use `spacing`.
uint32 count
# Arc length kept free of stitches at each end of the line [m] (>= 0).
float64 end_margin
