# One stitch of a wound plan (SI units); the stitch's poses are in the plan's frame_id.
# Index of the stitch along the wound line (0 at the first point); stitches are listed in the
# order they are executed.
uint32 index
# Arc length of the stitch from the first point of the wound line [m].
float64 arc_position
# The stitch's wound frame as executed: origin on the line, y along the line (the needle's
# rotation axis), z the tissue normal, x = y x z toward the entry side [m].
geometry_msgs/Pose frame
# The needle has a position meeting every constraint of the model at this stitch.
bool feasible
# Every sample is solved by IK for both arms within the joint limits less the margins.
bool reachable
# Why the stitch cannot be served (empty when feasible and reachable): the model constraint,
# or the arm, the sample and the joint at its limit (or the position error).
string reason
# Arm that drives the needle until the hand-off: "left" or "right" (empty if unreachable).
string driver_arm
# Driver's instrument roll about the needle tangent at the grasp [rad].
float64 driver_grasp_roll
# Driver's jaws swapped (half a turn about the jaw bisector).
bool driver_grasp_flipped
# Receiver's instrument roll about the needle tangent at the grasp [rad].
float64 receiver_grasp_roll
# Receiver's jaws swapped (half a turn about the jaw bisector).
bool receiver_grasp_flipped
# Needle centre in the stitch's wound frame [m] (x = s0, z = l0, y = 0).
geometry_msgs/Point center
# The six suture parameters the model predicts at this stitch (SI: m, rad).
SutureParameters predicted
# The stitch's planning cost (dimensionless; inf if infeasible).
float64 cost
# The stitch's needle and grasp poses (empty if infeasible).
NeedleTrajectory trajectory
# Probability that this stitch meets every constraint of the model under the planner's error
# model, robot errors linearised at this stitch's own driving arm (0 if it cannot be made).
float64 success_probability
# Predicted standard deviation of the six suture parameters (SI: m, rad; symmetry: of the
# signed centre offset; grasp_length unused, 0).
SutureParameters predicted_std
# Names of the model's constraints, in the order of constraint_probabilities.
string[] constraint_names
# Probability that each constraint holds at this stitch.
float64[] constraint_probabilities
