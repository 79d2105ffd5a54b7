"""An independent DDS peer: Cyclone DDS (PyPI `cyclonedds`), as an rclpy script would talk.

Usage: cyclone_peer.py NAMESPACE FREQUENCY_HZ

Publishes `stapes_motion` under NAMESPACE with ROS 2 names, types and default QoS: first one
malformed block (a NaN sample), then a 60 ms tone at 10 dB SPL as stapes velocity in 1 ms
blocks. Subscribes to `characteristic_place`, `neural_drive`, `cochlea/status` and `/rosout`.
Also reads `/diagnostics`. Prints one JSON object: the last place of the tone's stream, the channel with the highest
mean rate after 20 ms (its CF and rate, and the drive's source), the cochlea's rejection
count, and whether the rejection reached `/rosout`. Run it only inside a
private network namespace.
"""

import json
import math
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ros_idl import ROS_DEFAULT, ROS_DEFAULT_DEEP, DiagnosticArray, CharacteristicPlace, CochleaStatus, Header, Log, NeuralDrive, NeuralSpikes, StapesMotion, Time


RATE = 100_000.0
VELOCITY_AT_0_DB = 2e-9  # m/s amplitude at 0 dB SPL (the suite's level map)


def main():
    ns, freq = sys.argv[1].strip("/"), float(sys.argv[2])
    dp = DomainParticipant(int(__import__("os").environ.get("ROS_DOMAIN_ID", "0")))
    motion = DataWriter(dp, Topic(dp, f"rt/{ns}/stapes_motion", StapesMotion, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    places = DataReader(dp, Topic(dp, f"rt/{ns}/characteristic_place", CharacteristicPlace, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    drives = DataReader(dp, Topic(dp, f"rt/{ns}/neural_drive", NeuralDrive, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    spikes = DataReader(dp, Topic(dp, f"rt/{ns}/neural_spikes", NeuralSpikes, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    status = DataReader(dp, Topic(dp, f"rt/{ns}/cochlea/status", CochleaStatus, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    rosout = DataReader(dp, Topic(dp, "rt/rosout", Log, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    # Wait for the cochlea to match.
    deadline = time.time() + 20
    while motion.get_matched_subscriptions() == [] and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    header = Header(Time(0, 0), "")
    bad = StapesMotion(header, 76, 0, RATE, 1, False, [0.0, float("nan"), 0.0])
    motion.write(bad)
    stream, amp = 77, VELOCITY_AT_0_DB * 10 ** (10 / 20)
    n_total, block = int(0.06 * RATE), 100
    for start in range(0, n_total, block):
        samples = []
        for k in range(start, start + block):
            t = k / RATE
            gate = 0.5 * (1 - math.cos(math.pi * t / 2.5e-3)) if t < 2.5e-3 else 1.0
            samples.append(amp * gate * math.sin(2 * math.pi * freq * t))
        msg = StapesMotion(Header(Time(0, int(start / RATE * 1e9)), ""), stream, start, RATE, 1,
                           start + block >= n_total, samples)
        motion.write(msg)
        time.sleep(0.001)
    last, rejected, windows = None, None, 0
    neural = {"sums": None, "cfs": None, "frames": 0, "source": None}
    # Per fibre type: the spikes after 20 ms, and the count the drive's rates expect of them
    # (rate x frame period x fibres, summed over channels and frames).
    spiking = {"counts": [0, 0, 0], "frames": 0, "fibres": 0, "bad_times": 0}
    drive_frames = {}

    def take_spikes():
        for s in spikes.take(N=500):
            t = s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
            if s.stream_id != stream or t < 0.02:
                continue
            spiking["frames"] += 1
            spiking["fibres"] = int(s.fibres_per_type)
            counts = [0, 0, 0]
            for k in s.fibre_type:
                counts[int(k)] += 1
            spiking.setdefault("by_stamp", {})[round(t, 6)] = counts
            spiking["bad_times"] += sum(1 for x in s.time if not (0.0 < x <= s.frame_period + 1e-9))

    def take_drives():
        for d in drives.take(N=500):
            t = d.header.stamp.sec + d.header.stamp.nanosec * 1e-9
            if d.stream_id != stream or t < 0.02:
                continue
            if neural["sums"] is None:
                neural["sums"], neural["cfs"] = [0.0] * len(d.rate), list(d.characteristic_frequency)
            neural["sums"] = [a + r for a, r in zip(neural["sums"], d.rate)]
            drive_frames[round(t, 6)] = [sum(d.rate) * d.frame_period, sum(d.rate_msr) * d.frame_period,
                                         sum(d.rate_lsr) * d.frame_period]
            neural["frames"] += 1
            neural["source"] = d.header.frame_id

    deadline = time.time() + 20
    while time.time() < deadline and windows < 5:
        for p in places.take(N=50):
            if p.stream_id == stream:
                last, windows = p, windows + 1
        take_drives()
        take_spikes()
        time.sleep(0.02)
    # The drive runs behind the places: drain until nothing new for 0.5 s (at most 10 s).
    quiet_since, deadline = time.time(), time.time() + 10
    while time.time() - quiet_since < 0.5 and time.time() < deadline:
        before = neural["frames"]
        take_drives()
        take_spikes()
        if neural["frames"] != before:
            quiet_since = time.time()
        time.sleep(0.02)
    sums, cfs, frames, source = neural["sums"], neural["cfs"], neural["frames"], neural["source"]
    deadline = time.time() + 5
    while time.time() < deadline and rejected is None:
        for s in status.take(N=50):
            rejected = s.samples_rejected
        time.sleep(0.05)
    logged = [entry.msg for entry in rosout.take(N=200)]
    # The cochlea's /diagnostics entry: the highest level seen and its last rejection count.
    time.sleep(1.2)
    statuses = [st for arr in diagnostics.take(N=200) for st in arr.status]
    entries = [st for st in statuses if st.name == f"/{ns}/cochlea: model"]
    if entries:
        values = {kv.key: kv.value for kv in entries[-1].values}
        out_diag = {"diagnostics_level_max": max(st.level for st in entries),
                    "diagnostics_samples_rejected": int(values.get("samples_rejected", "-1"))}
    else:
        out_diag = {"diagnostics_level_max": None}
    readout = [st for st in statuses if st.name == f"/{ns}/readout: readout"]
    if readout:
        values = {kv.key: kv.value for kv in readout[-1].values}
        out_diag["readout_places_published"] = int(values.get("places_published", "-1"))
    out = {"windows": windows, "samples_rejected": rejected,
           "rosout_nan": any("NaN" in m for m in logged), **out_diag}
    if sums:
        best = max(range(len(sums)), key=lambda k: sums[k])
        out.update(best_channel_cf_hz=float(cfs[best]), best_channel_rate=sums[best] / frames,
                   neural_frames=frames, neural_source=source)
    if spiking["frames"]:
        # The frames whose drive and spikes both arrived.
        by_stamp = spiking.get("by_stamp", {})
        both = set(by_stamp) & set(drive_frames)
        expected = [sum(drive_frames[t][k] for t in both) * spiking["fibres"] for k in range(3)]
        spiking["counts"] = [sum(by_stamp[t][k] for t in both) for k in range(3)]
        out.update(spike_frames=spiking["frames"], spike_frames_matched=len(both), spike_fibres=spiking["fibres"],
                   spike_counts=spiking["counts"], spike_counts_expected=expected, spike_bad_times=spiking["bad_times"])
    if last is not None:
        out.update(peak_position_m=float(last.peak_position), characteristic_frequency_hz=float(last.characteristic_frequency))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
