# The six suture parameters of a stitch plus the hand-off grasp length (SI units).
# Entry angle between needle travel and tissue surface, beta_in [rad]; ideal pi/2.
float64 entry_angle
# Distance from the desired to the actual entry point along the surface, e_in [m]; ideal 0.
float64 entry_error
# Depth of the needle's lowest point below the wound edges, d_h [m].
float64 depth
# Distance of the needle centre from the wound's symmetry line, s_n [m]; ideal 0.
float64 symmetry
# Exit angle between needle travel and tissue surface, beta_out [rad]; ideal pi/2.
float64 exit_angle
# Distance from the desired to the actual exit point along the surface, e_out [m]; ideal 0.
float64 exit_error
# Needle length outside the tissue on each side at hand-off, l_g [m].
float64 grasp_length
