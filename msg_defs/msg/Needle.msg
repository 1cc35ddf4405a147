# A suture needle (SI units).
# Catalogue code of the needle, e.g. "CTX".
string name
# Manufacturer, e.g. "Ethicon"; empty when unknown.
string manufacturer
# Fraction of a full circle the needle's arc spans (0.25, 0.375, 0.5, 0.625) [1].
float64 shape
# Diameter of the needle's circle [m].
float64 diameter
# Length of the needle along its arc [m].
float64 arc_length
# Point type, e.g. "taper" or "reverse cutting"; empty when unknown.
string point_type
# Body type, e.g. "round body"; empty when unknown.
string body_type
