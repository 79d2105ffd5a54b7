# The ear-canal pressure at the probe, stimulus included: with the two-port middle ear
# (cochlea parameter middle_ear two_port or talmadge) the probe's source pressure minus the
# canal's compression by the drum, p_ec = p_src - K_ec G_me A_st x_s, so the emission is in it
# at every frequency the probe does not play. One message per cochlea/profile window (10 ms,
# 1000 samples at the default rate), every model step.

# stamp: simulation time of the first sample (the stream's sample index / sample_rate).
std_msgs/Header header
uint32 stream_id
# Index of the first sample within the stream (consumers detect gaps from it).
uint64 first_sample_index
# Hz (the cochlea's 1 / dt).
float64 sample_rate
# Pa, after each step.
float64[] pressure
