# What a stream plays: published (latched) by the stimulus node when it starts a stream, so
# that consumers know the stimulus of every stream_id (the readout's place_error).
# header.stamp: s, the time of the stream's first sample (0 for a new stream; for a
# continuation, its place in the timeline of the stream it continues).

std_msgs/Header header
uint32 stream_id
# Hz, the stream's sample rate.
float64 sample_rate
# Samples in the stream, delay included.
uint64 samples
StimulusSpec stimulus
# 0, or the stream this one continues: the cochlea restarted (or was reset) mid-stream, so the
# stimulus node goes on with the same sound under this new stream_id, sample indices from 0,
# while the cochlea starts from rest.
uint32 continues_stream_id
# Samples of the continued stream played before this one took over.
uint64 continues_from_sample
