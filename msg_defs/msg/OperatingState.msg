# Operating state of one arm, with the fields and meaning of CRTK's crtk_msgs/OperatingState
# (crtk_msgs is not on PyPI). Published latched (transient local) on <arm>/operating_state
# whenever it changes.
string ENABLED="ENABLED"
string DISABLED="DISABLED"
string PAUSED="PAUSED"
string FAULT="FAULT"

# stamp: when the state was entered (system time); frame_id: the arm's base frame.
std_msgs/Header header
# ENABLED: the arm accepts motion commands; DISABLED: motion refused (e-stop engaged, reset
# needed); PAUSED: motion held by the operator; FAULT: the driver cannot control the arm.
string state
# True once the arm knows its joint positions (homed); false means motion is refused.
bool is_homed
# True while the arm executes an ExecuteTrajectory goal.
bool is_busy
