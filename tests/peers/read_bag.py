"""Reads a rosbag2 bag with the independent `rosbags` package (PyPI) and prints one JSON
object: per topic its type and message count, and the characteristic places it holds, decoded
with the message definitions the bag itself carries.

    python3 read_bag.py BAG_DIR
"""

import json
import sys

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def main():
    store = get_typestore(Stores.ROS2_HUMBLE)
    out = {"topics": {}, "places": [], "neural_frames": 0}
    with Reader(sys.argv[1]) as reader:
        types = {}
        for c in reader.connections:
            out["topics"][c.topic] = {"type": c.msgtype, "count": c.msgcount}
            if c.msgtype.startswith("corti_msgs/") and c.msgdef and c.msgdef.data:
                types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
        store.register(types)
        for c, _t, raw in reader.messages():
            if c.msgtype == "corti_msgs/msg/CharacteristicPlace":
                m = store.deserialize_cdr(raw, c.msgtype)
                out["places"].append({"stream_id": int(m.stream_id), "peak_position": float(m.peak_position),
                                      "stimulus_frequency": float(m.stimulus_frequency)})
            elif c.msgtype == "corti_msgs/msg/NeuralDrive":
                m = store.deserialize_cdr(raw, c.msgtype)
                out["neural_frames"] += 1
                out["neural_channels"] = len(m.rate)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
