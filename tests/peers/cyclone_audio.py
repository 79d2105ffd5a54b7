"""A microphone driver as Cyclone DDS (PyPI `cyclonedds`) sees it: publishes ros-drivers
`audio_common_msgs/msg/AudioDataStamped` (S16LE, mono, 16 kHz, 20 ms chunks, best effort) on
NAMESPACE/stimulus/audio_in in real time, a tone of FREQUENCY_HZ at half full scale for
0.3 s, the first chunk stamped 1234.5 s. Reads `characteristic_place` and `stapes_motion`.
Prints one JSON object: the last place, the number of windows, and the stamp and index of the
first StapesMotion block of the live stream. Run it only inside a private network namespace.

With `--info RATE CHANNELS` it first publishes an AudioInfo (S16LE, wave) on
NAMESPACE/stimulus/audio_info and then sends that format: RATE Hz, CHANNELS interleaved, the
tone in channel 0 and a tone an octave and a half higher in the others.

Usage: cyclone_audio.py NAMESPACE FREQUENCY_HZ [--info RATE CHANNELS]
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

from ros_idl import (BEST_EFFORT, ROS_DEFAULT, ROS_DEFAULT_DEEP, AudioData, AudioDataStamped, AudioInfo,
                     CharacteristicPlace, Header, StapesMotion, Time)


def main():
    ns, freq = sys.argv[1].strip("/"), float(sys.argv[2])
    rate, channels, info = 16_000, 1, None
    if len(sys.argv) >= 6 and sys.argv[3] == "--info":
        rate, channels = int(sys.argv[4]), int(sys.argv[5])
        info = AudioInfo(channels, rate, "S16LE", 0, "wave")
    chunk = rate // 50
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    audio = DataWriter(dp, Topic(dp, f"rt/{ns}/stimulus/audio_in", AudioDataStamped, qos=BEST_EFFORT), qos=BEST_EFFORT)
    places = DataReader(dp, Topic(dp, f"rt/{ns}/characteristic_place", CharacteristicPlace, qos=ROS_DEFAULT),
                        qos=ROS_DEFAULT_DEEP)
    motion = DataReader(dp, Topic(dp, f"rt/{ns}/stapes_motion", StapesMotion, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    deadline = time.time() + 20
    while audio.get_matched_subscriptions() == [] and time.time() < deadline:
        time.sleep(0.05)
    if info is not None:
        infos = DataWriter(dp, Topic(dp, f"rt/{ns}/stimulus/audio_info", AudioInfo, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
        while infos.get_matched_subscriptions() == [] and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        infos.write(info)
    time.sleep(1.0)
    n = int(0.3 * rate)
    t = np.arange(n) / rate
    x = np.zeros((n, channels))
    x[:, 0] = np.sin(2 * math.pi * freq * t)
    x[:, 1:] = np.sin(2 * math.pi * 2.83 * freq * t)[:, None]
    x = np.round(0.5 * 32767 * x).astype("<i2").reshape(-1)
    start = time.time()
    for k in range(0, n, chunk):
        t = 1234.5 + k / rate
        stamp = Time(int(t), int(round((t - int(t)) * 1e9)))
        frames = x[k * channels:(k + chunk) * channels]
        audio.write(AudioDataStamped(Header(stamp, "mic"), AudioData(list(frames.tobytes()))))
        # Real time, as a driver delivers it.
        time.sleep(max(0.0, start + (k + chunk) / rate - time.time()))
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
