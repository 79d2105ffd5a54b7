# Pressure the cochlea sends back (when computed).

std_msgs/Header header
uint32 stream_id
# Hz.
float64 sample_rate
# Pa at the stapes (ear-canal side).
float64[] pressure
