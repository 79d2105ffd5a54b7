# The cochlea node's progress and counters (at 10 Hz or more; the stimulus paces by it).

std_msgs/Header header
uint32 stream_id
# The stream's position: the index of its next sample (steps done, plus samples skipped in
# gaps or shed; a stream joined after its start counts from its first block's index).
uint64 step_index
# s of simulated time in this stream.
float64 sim_time
# Simulated seconds per wall-clock second.
float64 real_time_factor
# StapesMotion messages rejected (NaN, wrong rate, bad size, ...).
uint64 samples_rejected
# Gaps or overlaps in first_sample_index.
uint64 gaps_detected
# Samples of the streams that were never stepped: shed by the cochlea when it fell behind a
# real-time source (it keeps the newest max_backlog_s), missing in gaps, or refused because
# its queue was full. A consumer that needs every sample watches this stay 0.
uint64 samples_lost
# "idle", "running", "ended", ...
string state
