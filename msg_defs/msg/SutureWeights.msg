# Weights of the six normalised suture-parameter errors in the planning cost (>= 0, not all 0).
# Weight of the entry angle's distance from pi/2 [1].
float64 entry_angle 1.0
# Weight of the entry point's error [1].
float64 entry_error 1.0
# Weight of the depth's distance from the desired depth [1].
float64 depth 1.0
# Weight of the needle centre's distance from the wound's symmetry line [1].
float64 symmetry 1.0
# Weight of the exit angle's distance from pi/2 [1].
float64 exit_angle 1.0
# Weight of the exit point's error [1].
float64 exit_error 1.0
