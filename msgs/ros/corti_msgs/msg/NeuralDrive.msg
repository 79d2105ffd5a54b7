# Auditory-nerve drive per channel.

std_msgs/Header header
uint32 stream_id
# s between frames.
float64 frame_period
# Hz, per channel.
float32[] characteristic_frequency
# spikes/s, per channel: high-spontaneous-rate fibres (HSR, > 18 spikes/s in silence; the
# only type before the medium and low ones were added after it).
float32[] rate
# spikes/s, per channel: medium-spontaneous-rate fibres (MSR, 0.5-18 spikes/s in silence).
float32[] rate_msr
# spikes/s, per channel: low-spontaneous-rate fibres (LSR, < 0.5 spikes/s in silence).
float32[] rate_lsr
