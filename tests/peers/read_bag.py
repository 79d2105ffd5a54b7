"""Reads a rosbag2 bag with the independent `rosbags` package (PyPI) and prints one JSON
object: per topic its type and message count, the characteristic places, neural frames and
spikes it holds, decoded
with the message definitions the bag itself carries.

    python3 read_bag.py BAG_DIR
"""

import json
import sys

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def main():
    store = get_typestore(Stores.ROS2_HUMBLE)
    out = {"topics": {}, "places": [], "neural_frames": 0, "spikes": 0, "spike_types": [], "read": 0}
    snapshots, peaks = [], []
    with Reader(sys.argv[1]) as reader:
        types = {}
        for c in reader.connections:
            out["topics"][c.topic] = {"type": c.msgtype, "count": c.msgcount}
            if c.msgtype.startswith("corti_msgs/") and c.msgdef and c.msgdef.data:
                types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
        store.register(types)
        for c, _t, raw in reader.messages():
            out["read"] += 1
            if c.msgtype == "corti_msgs/msg/CharacteristicPlace":
                m = store.deserialize_cdr(raw, c.msgtype)
                out["places"].append({"stream_id": int(m.stream_id), "peak_position": float(m.peak_position),
                                      "stimulus_frequency": float(m.stimulus_frequency)})
            elif c.msgtype == "corti_msgs/msg/CochleaProfile":
                m = store.deserialize_cdr(raw, c.msgtype)
                stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                entry = (int(m.stream_id), int(m.step_index), stamp, float(m.window), [abs(float(v)) for v in m.rl_displacement])
                (snapshots if m.reduction == 0 else peaks).append(entry)
            elif c.msgtype == "corti_msgs/msg/NeuralDrive":
                m = store.deserialize_cdr(raw, c.msgtype)
                out["neural_frames"] += 1
                out["neural_channels"] = len(m.rate)
            elif c.msgtype == "sensor_msgs/msg/Image":
                # The live cochleagram: rows of place (base at the top), the newest column at
                # the right. Where in it is the brightest pixel of the newest column?
                m = store.deserialize_cdr(raw, c.msgtype)
                h, w, step, data = int(m.height), int(m.width), int(m.step), bytes(m.data)
                if len(data) != h * step:
                    raise SystemExit(f"Image of {len(data)} bytes for {h} rows of {step}")
                bpp = 3 if m.encoding == "rgb8" else 2
                # Viridis brightens from dark blue to yellow: red + green grows with the value.
                def value(r, j):
                    at = r * step + j * bpp
                    return data[at] + data[at + 1] if bpp == 3 else data[at] | (data[at + 1] << 8)
                newest = [value(r, w - 1) for r in range(h)]
                out["images"] = out.get("images", 0) + 1
                if max(newest) > min(newest):
                    out["image"] = {"height": h, "width": w, "encoding": m.encoding, "step": step,
                                    "brightest_row": max(range(h), key=lambda r: newest[r]),
                                    "stamp": m.header.stamp.sec + m.header.stamp.nanosec * 1e-9}
            elif c.msgtype == "corti_msgs/msg/NeuralSpikes":
                m = store.deserialize_cdr(raw, c.msgtype)
                if not len(m.channel) == len(m.fibre_type) == len(m.fibre) == len(m.time):
                    raise SystemExit("NeuralSpikes with lists of different lengths")
                out["spikes"] += len(m.time)
                out["spike_types"] = sorted(set(out["spike_types"]) | {int(t) for t in m.fibre_type})
    # Decimated frames (SNAPSHOT) against the PEAK_ABS profile of the window that holds them:
    # no snapshot may exceed its window's peak, segment by segment.
    out["snapshots"] = len(snapshots)
    out["snapshot_segments"] = len(snapshots[0][4]) if snapshots else 0
    out["snapshot_max"] = max((max(s[4]) for s in snapshots if s[4]), default=0.0)
    checked, excess = 0, -float("inf")
    for stream, step, _stamp, _w, rl in snapshots:
        for pstream, pstep, pstamp, pwindow, prl in peaks:
            steps = round(pwindow * pstep / pstamp) if pstamp > 0 else 0
            if pstream == stream and pstep - steps < step <= pstep and len(prl) == len(rl):
                checked += 1
                excess = max(excess, max(a - b for a, b in zip(rl, prl)))
                break
    out["snapshots_checked"] = checked
    out["snapshot_excess"] = excess if checked else None
    print(json.dumps(out))


if __name__ == "__main__":
    main()
