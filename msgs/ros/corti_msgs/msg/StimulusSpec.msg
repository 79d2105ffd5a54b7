# What the stimulus node plays (the request of stimulus/play).

uint8 SILENCE=0
uint8 TONE=1
uint8 TWO_TONE=2
uint8 CLICK=3
uint8 CHIRP=4
uint8 NOISE=5
uint8 WAV_FILE=6
uint8 BAG=7
# Two primaries for a DPOAE: frequency = f1 < frequency2 = f2 (Hz), level_db_spl = L1,
# level2_db_spl = L2, both dB re 20 uPa amplitude *in the ear canal* of the
# two-port middle ear (the stimulus node calibrates the source); f1 and f2 are put on the
# 20 Hz grid of the cochlea's DP analysis, and the announced stream says them.
uint8 DPOAE=8

uint8 kind
# Hz: the tone, the first of two tones, the chirp's start.
float64 frequency
# Hz: the second tone, the chirp's end.
float64 frequency2
# dB SPL re 20 uPa (the one non-SI quantity): of the tone amplitude, of the noise RMS.
float64 level_db_spl
# dB re 20 uPa: the second primary of a DPOAE (L2).
float64 level2_db_spl
# rad, of the (first) tone.
float64 phase
# s; 0 plays a file or bag to its end.
float64 duration
# s, raised-cosine on and off ramps.
float64 ramp_duration
# s of silence before the stimulus.
float64 delay
# WAV path or bag (directory or file).
string uri
# Audio topic in the bag ("" picks the only one).
string bag_topic
# s into the file or bag.
float64 start_offset
# dB applied to file or bag audio.
float64 gain_db
# Repeat a file or bag until stopped.
bool loop
