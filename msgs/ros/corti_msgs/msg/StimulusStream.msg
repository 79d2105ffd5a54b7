# What a stream plays: published (latched) by the stimulus node when it starts a stream, so
# that consumers know the stimulus of every stream_id (the readout's place_error).

std_msgs/Header header
uint32 stream_id
# Hz, the stream's sample rate.
float64 sample_rate
# Samples in the stream, delay included.
uint64 samples
StimulusSpec stimulus
