# Time-stamped SE(3) trajectory of a fixed-centre needle motion (SI units), N samples.
# All poses are in header.frame_id (the frame of the request's wound_frame, i.e. the robot base).
# Pose arrays are packed, POSE_SIZE numbers per sample, sample after sample:
#   x y z (position, m)  qx qy qz qw (unit quaternion, geometry_msgs/Quaternion order)
# so each holds POSE_SIZE * N values (numpy: reshape(N, 7)). Packed float64 arrays rather than
# geometry_msgs/Pose[] because rclpy converts a few thousand Pose objects in tens of ms, an array
# in microseconds: the planner's service latency is dominated by that otherwise.

# Numbers per packed pose: x y z qx qy qz qw.
uint8 POSE_SIZE=7

# Values of phase[]: moving along the tissue normal to the entry point.
uint8 PHASE_APPROACH=0
# The tip enters the tissue.
uint8 PHASE_BITE=1
# The driver turns the needle through the tissue.
uint8 PHASE_DRIVE=2
# Both instruments hold the needle; the grasp passes from driver to receiver.
uint8 PHASE_HANDOFF=3
# The receiver pulls the needle out along its arc.
uint8 PHASE_EXTRACTION=4
# The needle, out of the tissue, moves away along the tissue normal.
uint8 PHASE_RELEASE=5

# Stamp of the plan; frame_id of every pose below (never empty).
std_msgs/Header header
# The wound frame the trajectory was planned in, expressed in header.frame_id [m].
geometry_msgs/Pose wound_pose
# Per sample (N values): nominal time since the start of the trajectory [s], strictly increasing.
float64[] time_from_start
# Per sample: needle rotation about its centre since the bite [rad].
float64[] rotation_angle
# Per sample: motion phase, one of the PHASE_* values above.
uint8[] phase
# Per sample: true while the driving instrument holds the needle.
bool[] driver_grasping
# Per sample: true while the receiving instrument holds the needle.
bool[] receiver_grasping
# Packed needle poses (POSE_SIZE * N values; m): origin at the needle centre, z along the
# rotation axis, x toward the tip.
float64[] needle_poses
# Packed grasp frames of the driving instrument on the needle (POSE_SIZE * N values; m).
float64[] driver_grasp_poses
# Packed grasp frames of the receiving instrument on the needle (POSE_SIZE * N values; m).
float64[] receiver_grasp_poses
