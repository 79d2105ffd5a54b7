# State along the cochlea, reduced over a window of steps.

uint8 SNAPSHOT=0   # the last step of the window
uint8 PEAK_ABS=1   # largest magnitude over the window
uint8 RMS=2        # root mean square over the window

# stamp: simulation time of the window's last step.
std_msgs/Header header
uint32 stream_id
# Step of the window's end within the stream.
uint64 step_index
# SNAPSHOT, PEAK_ABS or RMS.
uint8 reduction
# s, length of the window.
float64 window
# m, per segment.
float32[] bm_displacement
# m, per segment.
float32[] rl_displacement
# V, per segment.
float32[] ohc_potential
# m/s, per segment: the root mean square of the RL velocity over the window, whatever the
# reduction (what the readout's neural drive needs without the full-rate frames; empty in
# profiles of an earlier cochlea and in decimated frames).
float32[] rl_velocity_rms
# m, per segment: the root mean square of the RL displacement over the window (empty likewise).
float32[] rl_displacement_rms
