# Marks the start and end of a recorded suturing trial.
# Value of event: the trial starts.
uint8 EVENT_START=0
# Value of event: the trial ended normally.
uint8 EVENT_END=1
# Value of event: the trial was aborted (note says why).
uint8 EVENT_ABORTED=2

# Time of the event; frame_id raven_base.
std_msgs/Header header
# One of the EVENT_* values above.
uint8 event
# Index of the trial in its run, from 0.
uint32 trial_index
# Seed of the trial's random perturbations.
uint64 seed
# Free text: the trial's settings, or why it was aborted.
string note
