# A stamped word (crtk_msgs 1.3.0), e.g. a state command: enable, disable, home, unhome,
# pause, resume.
std_msgs/Header header
string string
