# Auditory-nerve drive per channel.

std_msgs/Header header
uint32 stream_id
# s between frames.
float64 frame_period
# Hz, per channel.
float32[] characteristic_frequency
# spikes/s, per channel.
float32[] rate
