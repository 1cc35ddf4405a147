# Time-stamped SE(3) trajectory of a fixed-centre needle motion (SI units), N samples.
# All poses are in header.frame_id (the frame of the request's wound_frame, i.e. the robot base).
#
# Pose arrays are packed, POSE_SIZE numbers per sample, sample after sample:
#   x y z (position, m)  qx qy qz qw (unit quaternion, geometry_msgs/Quaternion order)
# so each holds POSE_SIZE * N values (numpy: reshape(N, 7)). Packed float64 arrays rather than
# geometry_msgs/Pose[] because rclpy converts a few thousand Pose objects in tens of ms, an array
# in microseconds: the planner's service latency is dominated by that otherwise.
uint8 POSE_SIZE=7

uint8 PHASE_APPROACH=0
uint8 PHASE_BITE=1
uint8 PHASE_DRIVE=2
uint8 PHASE_HANDOFF=3
uint8 PHASE_EXTRACTION=4
uint8 PHASE_RELEASE=5

std_msgs/Header header
# The wound frame the trajectory was planned in, expressed in header.frame_id.
geometry_msgs/Pose wound_pose
# Per sample (N values each):
# Nominal time since the start of the trajectory [s], strictly increasing.
float64[] time_from_start
# Needle rotation about its centre since the bite [rad].
float64[] rotation_angle
uint8[] phase
bool[] driver_grasping
bool[] receiver_grasping
# Packed poses (POSE_SIZE * N values each, see above).
# Needle frame: origin at the needle centre, z along the rotation axis, x toward the tip.
float64[] needle_poses
# Grasp frames of the driving and receiving instruments on the needle.
float64[] driver_grasp_poses
float64[] receiver_grasp_poses
