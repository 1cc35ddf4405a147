# What one recorded trial really was, for the analysis (suture_trials with injected errors):
# the plan saw a perturbed measurement of this tissue, and the needle sat off the plan's grasp.
std_msgs/Header header
# The trial these errors belong to (as in its TrialMarker).
uint32 trial_index
# The true tissue geometry (SI); its wound_frame is the true wound pose in the robot base frame.
TissueGeometry tissue
# The needle sits this much further out of the driver's jaw toward its tip, along the needle [m].
float64 grasp_slide
# The needle is turned in its plane about the grasp point by this angle [rad] (right-handed
# about the needle's rotation axis, the wound frame's y axis).
float64 grasp_angle
