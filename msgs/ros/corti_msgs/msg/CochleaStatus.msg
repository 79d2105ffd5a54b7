# The cochlea node's progress and counters (at 10 Hz or more; the stimulus paces by it).

std_msgs/Header header
uint32 stream_id
# Steps done in this stream.
uint64 step_index
# s of simulated time in this stream.
float64 sim_time
# Simulated seconds per wall-clock second.
float64 real_time_factor
# StapesMotion messages rejected (NaN, wrong rate, bad size, ...).
uint64 samples_rejected
# Gaps or overlaps in first_sample_index.
uint64 gaps_detected
# "idle", "running", "ended", ...
string state
