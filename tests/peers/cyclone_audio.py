"""A microphone driver as Cyclone DDS (PyPI `cyclonedds`) sees it: publishes ros-drivers
`audio_common_msgs/msg/AudioDataStamped` (S16LE, mono, 16 kHz, 20 ms chunks, best effort) on
NAMESPACE/stimulus/audio_in in real time, a tone of FREQUENCY_HZ at half full scale for
0.3 s, the first chunk stamped 1234.5 s. Reads `characteristic_place` and `stapes_motion`.
Prints one JSON object: the last place, the number of windows, and the stamp and index of the
first StapesMotion block of the live stream. Run it only inside a private network namespace.

Usage: cyclone_audio.py NAMESPACE FREQUENCY_HZ
"""

import json
import math
import os
import sys
import time

import numpy as np
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ros_idl import (BEST_EFFORT, ROS_DEFAULT, ROS_DEFAULT_DEEP, AudioData, AudioDataStamped, CharacteristicPlace,
                     Header, StapesMotion, Time)

RATE, CHUNK = 16_000, 320


def main():
    ns, freq = sys.argv[1].strip("/"), float(sys.argv[2])
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    audio = DataWriter(dp, Topic(dp, f"rt/{ns}/stimulus/audio_in", AudioDataStamped, qos=BEST_EFFORT), qos=BEST_EFFORT)
    places = DataReader(dp, Topic(dp, f"rt/{ns}/characteristic_place", CharacteristicPlace, qos=ROS_DEFAULT),
                        qos=ROS_DEFAULT_DEEP)
    motion = DataReader(dp, Topic(dp, f"rt/{ns}/stapes_motion", StapesMotion, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    deadline = time.time() + 20
    while audio.get_matched_subscriptions() == [] and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    n = int(0.3 * RATE)
    x = np.round(0.5 * 32767 * np.sin(2 * math.pi * freq * np.arange(n) / RATE)).astype("<i2")
    start = time.time()
    for k in range(0, n, CHUNK):
        t = 1234.5 + k / RATE
        stamp = Time(int(t), int(round((t - int(t)) * 1e9)))
        audio.write(AudioDataStamped(Header(stamp, "mic"), AudioData(list(x[k:k + CHUNK].tobytes()))))
        # Real time, as a driver delivers it.
        time.sleep(max(0.0, start + (k + CHUNK) / RATE - time.time()))
    first, last, windows = None, None, 0
    deadline = time.time() + 10
    while time.time() < deadline:
        for m in motion.take(N=1000):
            if first is None or m.first_sample_index < first[1]:
                first = (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.first_sample_index, m.stream_id)
        for p in places.take(N=100):
            if first is not None and p.stream_id == first[2]:
                last, windows = p, windows + 1
        if windows >= 20:
            break
        time.sleep(0.05)
    out = {"windows": windows}
    if first is not None:
        out.update(first_stamp_s=first[0], first_index=first[1])
    if last is not None:
        out.update(peak_position_m=float(last.peak_position))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
