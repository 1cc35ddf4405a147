# CRTK operating state of one arm (crtk_msgs 1.3.0: same fields, same type hash).
# stamp: when this state was entered; frame_id: the arm's base frame.
std_msgs/Header header
# DISABLED, ENABLED, PAUSED or FAULT.
string state
# True once the arm has been homed; motion is refused before.
bool is_homed
# True while the arm executes a move (move_jp, move_cp, home, a trajectory goal).
bool is_busy
