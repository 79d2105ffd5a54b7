# Where along the cochlea the response peaks.

std_msgs/Header header
uint32 stream_id
# s, the window the peak was taken over.
float64 window
uint32 peak_index
# m from the base.
float32 peak_position
# m, the peak's amplitude.
float32 peak_value
# Hz, Greenwood's map at the peak.
float32 characteristic_frequency
# Hz, NaN if unknown.
float32 stimulus_frequency
# m, peak minus the Greenwood place of the stimulus, NaN if unknown or if that place lies
# outside the cochlea (a stimulus above the base's characteristic frequency, 20.7 kHz).
float32 place_error
# Secondary peaks within peak_threshold_db of the largest, largest first:
# m from the base, m, and Hz (Greenwood's map at each).
float32[] secondary_position
float32[] secondary_value
float32[] secondary_frequency
