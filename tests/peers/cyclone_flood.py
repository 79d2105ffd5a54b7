"""A source far faster than the cochlea: Cyclone DDS (PyPI `cyclonedds`) floods `stapes_motion`.

Usage: cyclone_flood.py NAMESPACE SECONDS COCHLEA_PID

Publishes two streams (ids 91 and 92), each SECONDS of a 1 kHz tone at 60 dB SPL as stapes
velocity in 1 ms blocks, as fast as Cyclone DDS takes them (no pacing, no flow control), and
after each waits until the cochlea's `cochlea/status` reports the stream's end (its
`step_index` at the stream's length). Prints one JSON object: per stream the samples sent,
the last `step_index`, the change of `samples_lost`, `gaps_detected` and `samples_rejected`,
the seconds the flood took and the seconds from its last block to the stream's end in the
status; the cochlea's resident memory (kB, /proc) after each stream; whether a line about shed
samples reached `/rosout`; the highest level of the cochlea's `/diagnostics`. Run it only
inside a private network namespace.
"""

import json
import math
import os
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ros_idl import ROS_DEFAULT, ROS_DEFAULT_DEEP, CochleaStatus, DiagnosticArray, Header, Log, StapesMotion, Time

RATE = 100_000.0
VELOCITY_AT_0_DB = 2e-9  # m/s amplitude at 0 dB SPL (the suite's level map)
BLOCK = 100


def rss_kb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def main():
    ns, seconds, pid = sys.argv[1].strip("/"), float(sys.argv[2]), int(sys.argv[3])
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    motion = DataWriter(dp, Topic(dp, f"rt/{ns}/stapes_motion", StapesMotion, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    status = DataReader(dp, Topic(dp, f"rt/{ns}/cochlea/status", CochleaStatus, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    rosout = DataReader(dp, Topic(dp, "rt/rosout", Log, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray, qos=ROS_DEFAULT), qos=ROS_DEFAULT_DEEP)
    deadline = time.time() + 20
    while motion.get_matched_subscriptions() == [] and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    amp = VELOCITY_AT_0_DB * 10 ** (60 / 20)
    # 1 kHz at 100 kHz: every 1 ms block is one period (the first with a 2.5 ms onset ramp).
    period = [amp * math.sin(2 * math.pi * 1000.0 * k / RATE) for k in range(BLOCK)]
    total = int(seconds * RATE) // BLOCK * BLOCK
    latest = {"st": None}

    def drain():
        for s in status.take(N=100):
            latest["st"] = s
        return latest["st"]

    drain()
    out = {"streams": [], "rss_kb": []}
    for stream in (91, 92):
        before = drain()
        base = (before.samples_lost, before.gaps_detected, before.samples_rejected) if before else (0, 0, 0)
        t0 = time.time()
        for start in range(0, total, BLOCK):
            if start < 250:
                samples = [v * 0.5 * (1 - math.cos(math.pi * (start + k) / 250)) if start + k < 250 else v
                           for k, v in enumerate(period)]
            else:
                samples = period
            sec, sub = divmod(start, int(RATE))
            msg = StapesMotion(Header(Time(sec, int(sub / RATE * 1e9)), ""), stream, start, RATE, 1,
                               start + BLOCK >= total, samples)
            motion.write(msg)
        t_flood = time.time() - t0
        t1, end_s = time.time(), None
        while time.time() < t1 + 60:
            st = drain()
            if st is not None and st.stream_id == stream and st.step_index >= total:
                end_s = time.time() - t1
                break
            time.sleep(0.01)
        time.sleep(0.3)
        st = drain()
        out["streams"].append({
            "stream_id": stream,
            "samples_sent": total,
            "step_index": st.step_index if st is not None and st.stream_id == stream else None,
            "samples_lost": (st.samples_lost - base[0]) if st is not None else None,
            "gaps_detected": (st.gaps_detected - base[1]) if st is not None else None,
            "samples_rejected": (st.samples_rejected - base[2]) if st is not None else None,
            "flood_s": t_flood,
            "end_after_flood_s": end_s,
        })
        out["rss_kb"].append(rss_kb(pid))
    time.sleep(1.2)
    logged = [entry.msg for entry in rosout.take(N=1000)]
    out["rosout_shed"] = any("shed" in m for m in logged)
    entries = [st for arr in diagnostics.take(N=500) for st in arr.status if st.name == f"/{ns}/cochlea: model"]
    out["diagnostics_level_max"] = max((st.level for st in entries), default=None)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
