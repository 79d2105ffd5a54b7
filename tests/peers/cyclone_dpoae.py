"""Measures a DP-gram over DDS, from Cyclone DDS (PyPI `cyclonedds`): asks the stimulus node
for DPOAE primaries over `stimulus/play` and reads the cochlea's `dpoae` result of each stream,
and counts the `otoacoustic_emission` blocks of the stream (the rclpy example
`examples/rclpy/dpgram.py` does the same with rclpy).

Usage: cyclone_dpoae.py NODE_NAMESPACE L1 L2 F2 [F2 ...]

Prints one JSON object per f2: the result's fields, and the emission blocks of its stream
(how many, whether their sample indices follow each other, their sample rate). Run it only
inside a private network namespace.
"""

import json
import os
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from cyclone_params import call
from ros_idl import ROS_DEFAULT, ROS_DEFAULT_DEEP, DpoaeResult, OtoacousticEmission, PlayRequest, PlayResponse, StimulusSpec

DPOAE = 8


def main():
    ns = sys.argv[1].rstrip("/")
    l1, l2 = float(sys.argv[2]), float(sys.argv[3])
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    results = DataReader(dp, Topic(dp, f"rt{ns}/dpoae", DpoaeResult, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    blocks = DataReader(dp, Topic(dp, f"rt{ns}/otoacoustic_emission", OtoacousticEmission, qos=ROS_DEFAULT),
                        qos=ROS_DEFAULT_DEEP)
    deadline = time.time() + 20
    while (not results.get_matched_publications() or not blocks.get_matched_publications()) and time.time() < deadline:
        time.sleep(0.05)
    emissions = []
    for f2 in (float(f) for f in sys.argv[4:]):
        f1 = round(f2 / 1.22 / 20.0) * 20.0
        spec = StimulusSpec(kind=DPOAE, frequency=f1, frequency2=f2, level_db_spl=l1, level2_db_spl=l2, phase=0.0,
                            duration=0.2, ramp_duration=0.01, delay=0.0, uri="", bag_topic="", start_offset=0.0,
                            gain_db=0.0, loop=False)
        reply = call(dp, f"{ns}/stimulus", "play", PlayRequest, PlayResponse, PlayRequest(spec))
        if not reply.accepted:
            raise SystemExit(f"f2 {f2}: rejected: {reply.message}")
        got = None
        end = time.time() + 120
        while got is None and time.time() < end:
            emissions += blocks.take(N=1000)
            for r in results.take(N=10):
                if r.stream_id == reply.stream_id:
                    got = r
            time.sleep(0.02)
        if got is None:
            raise SystemExit(f"f2 {f2}: no dpoae result for stream {reply.stream_id}")
        time.sleep(0.2)
        emissions += blocks.take(N=1000)
        mine = sorted((b for b in emissions if b.stream_id == reply.stream_id), key=lambda b: b.first_sample_index)
        follow = all(a.first_sample_index + len(a.pressure) == b.first_sample_index for a, b in zip(mine, mine[1:]))
        out = {k: getattr(got, k) for k in ("stream_id", "f1", "f2", "fdp", "l1_db", "l2_db", "l1_measured_db",
                                            "l2_measured_db", "ldp_db", "noise_floor_db", "snr_db", "present",
                                            "steady", "level_ref")}
        out["emission_blocks"] = len(mine)
        out["emission_samples"] = sum(len(b.pressure) for b in mine)
        out["emission_in_sequence"] = follow and bool(mine) and mine[0].first_sample_index == 0
        out["emission_rate_hz"] = mine[0].sample_rate if mine else None
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
