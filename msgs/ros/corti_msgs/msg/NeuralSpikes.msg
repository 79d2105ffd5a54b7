# Spikes of the readout's auditory-nerve fibres over one frame period of `neural_drive`.
# Each channel of `neural_drive` carries `fibres_per_type` fibres of each of the three types,
# drawn from its rates as renewal processes with the synapse's dead time (seeded,
# reproducible).

uint8 HSR=0   # high spontaneous rate
uint8 MSR=1   # medium spontaneous rate
uint8 LSR=2   # low spontaneous rate

# stamp: simulated time of the frame's end, as neural_drive's.
std_msgs/Header header
uint32 stream_id
# s: the frame covers the simulated times (stamp - frame_period, stamp].
float64 frame_period
# Fibres per channel and type.
uint16 fibres_per_type
# Hz, per channel (as neural_drive's).
float32[] characteristic_frequency
# Per spike: its channel (index into characteristic_frequency).
uint16[] channel
# Per spike: HSR, MSR or LSR.
uint8[] fibre_type
# Per spike: the fibre within its channel and type (0 to fibres_per_type - 1).
uint16[] fibre
# Per spike: s after the frame's start (stamp - frame_period), in steps of the model's dt.
float32[] time
