# Operating state of one arm, with the fields and meaning of CRTK's crtk_msgs/OperatingState
# (crtk_msgs is not on PyPI); latched (transient local) on <arm>/operating_state, on change.
# Values of state: the arm accepts motion commands.
string ENABLED="ENABLED"
# Motion refused until enabled again (the e-stop is engaged; call /estop_reset).
string DISABLED="DISABLED"
# Motion held by the operator (not produced by the mock driver, which has no pause).
string PAUSED="PAUSED"
# The driver cannot control the arm (its control loop failed); the arm holds.
string FAULT="FAULT"

# stamp: when this state was entered (system time); frame_id: the arm's base frame.
std_msgs/Header header
# One of the values above.
string state
# True once the arm knows its joint positions (homed); false: motion is refused.
bool is_homed
# True while the arm executes an ExecuteTrajectory goal.
bool is_busy
