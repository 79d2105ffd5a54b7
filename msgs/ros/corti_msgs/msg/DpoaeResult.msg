# A distortion-product otoacoustic emission, read by the cochlea from the last 0.1 s of the
# ear-canal pressure of a DPOAE (or on-grid TWO_TONE) stream when the stream ends.
# Levels are dB re 20 uPa amplitude (level_ref); subtract 3.01 dB for rms dB SPL.

# stamp: simulation time of the end of the stream.
std_msgs/Header header
uint32 stream_id
# Hz: the primaries as played (on the 20 Hz grid) and 2 f1 - f2.
float64 f1
float64 f2
float64 fdp
# dB: the primaries' levels asked for and as measured in the ear canal.
float64 l1_db
float64 l2_db
float64 l1_measured_db
float64 l2_measured_db
# dB and rad: 2 f1 - f2 in the ear canal.
float64 ldp_db
float64 phase_rad
# dB: the mean of the 10 bins nearest fdp off the lattice gcd(f1, f2); snr_db = ldp_db - floor.
float64 noise_floor_db
float64 snr_db
# snr_db >= 6.
bool present
# The window's two halves within 1 dB at fdp and the floor below -30 dB.
bool steady
# dB: 2 f2 - f1 and 3 f1 - 2 f2.
float64 l_2f2_f1_db
float64 l_3f1_2f2_db
# "20uPa_amplitude".
string level_ref
