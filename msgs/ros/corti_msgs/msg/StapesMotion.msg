# A block of stapes motion samples (about 1 ms), the input of the cochlea.
# Consumers detect gaps and overlaps from stream_id and first_sample_index alone.

uint8 DISPLACEMENT=0   # samples in m
uint8 VELOCITY=1       # samples in m/s
uint8 ACCELERATION=2   # samples in m/s^2

# stamp: simulation time of the first sample, stream origin + first_sample_index / sample_rate.
std_msgs/Header header
# New for every stimulus.
uint32 stream_id
# Index of the first sample within the stream.
uint64 first_sample_index
# Hz; must equal the cochlea's 1 / dt.
float64 sample_rate
# DISPLACEMENT, VELOCITY or ACCELERATION.
uint8 quantity
# The last block of the stream.
bool end_of_stream
# In the unit of quantity, positive into the cochlea.
float64[] samples
