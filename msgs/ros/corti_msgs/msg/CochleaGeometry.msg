# The cochlea's segments (latched: reliable, transient local, depth 1).

std_msgs/Header header
# Model name, e.g. "liu_neely_2010".
string model
uint32 n_segments
# m, BM length.
float64 length
# m from the base, per segment.
float32[] position
# Hz, per segment.
float32[] characteristic_frequency
# iceoryx2 service of the full-rate frames, "" when off.
string bulk_service
