# The cochlea's segments (latched: reliable, transient local, depth 1).

std_msgs/Header header
# Model name, e.g. "liu_neely_2010".
string model
uint32 n_segments
# m, BM length.
float64 length
# m from the base, per segment.
float32[] position
# Hz, per segment.
float32[] characteristic_frequency
# iceoryx2 service of the full-rate frames, "" when off.
string bulk_service
# The hearing loss applied (the cochlea's `audiogram` parameter, HZ:DB pairs in dB HL), "" for
# the normal ear.
string audiogram
# Per segment, the factor on the OHC gain of that loss (1 normal, 0 none); empty for the
# normal ear.
float32[] ohc_gain
# Per segment, dB: the part of the loss that the OHCs cannot account for, which the readout
# applies as inner-hair-cell / neural loss (it attenuates the IHC drive of the channel at
# that segment); empty for the normal ear.
float32[] ihc_loss_db
