"""Reads and sets a ROS parameter of a node over the rcl_interfaces services, from Cyclone DDS
(PyPI `cyclonedds`), with the Fast DDS ("Enhanced") service mapping as rmw_fastrtps uses.

Usage: cyclone_params.py NODE_FQN NAME NEW_DOUBLE

Prints one JSON object: the value before, whether the set succeeded (and why not), the value
after, the result of setting the same parameter to a string (a wrong type) and out of range,
and of setting `frame_rate_hz` (read at start-up only). Run it only inside a private network namespace.
"""

import json
import os
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ros_idl import ROS_DEFAULT, GetRequest, GetResponse, Parameter, ParameterValue, SetRequest, SetResponse


QOS = ROS_DEFAULT


def value(v):
    base = dict(type=0, bool_value=False, integer_value=0, double_value=0.0, string_value="",
                byte_array_value=[], bool_array_value=[], integer_array_value=[], double_array_value=[],
                string_array_value=[])
    if isinstance(v, float):
        base.update(type=3, double_value=v)
    elif isinstance(v, str):
        base.update(type=4, string_value=v)
    return ParameterValue(**base)


def call(dp, node, service, req_type, resp_type, request):
    w = DataWriter(dp, Topic(dp, f"rq{node}/{service}Request", req_type, qos=QOS), qos=QOS)
    r = DataReader(dp, Topic(dp, f"rr{node}/{service}Reply", resp_type, qos=QOS), qos=QOS)
    deadline = time.time() + 20
    while (not w.get_matched_subscriptions() or not r.get_matched_publications()) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    for _ in range(10):
        w.write(request)
        end = time.time() + 1.0
        while time.time() < end:
            got = r.take(N=1)
            if got:
                return got[0]
            time.sleep(0.02)
    raise SystemExit(f"no reply from {node}/{service}")


def get(dp, node, name):
    reply = call(dp, node, "get_parameters", GetRequest, GetResponse, GetRequest([name]))
    v = reply.values[0]
    return {1: v.bool_value, 2: v.integer_value, 3: v.double_value, 4: v.string_value}.get(v.type)


def set_(dp, node, name, v):
    reply = call(dp, node, "set_parameters", SetRequest, SetResponse, SetRequest([Parameter(name, value(v))]))
    return {"successful": reply.results[0].successful, "reason": reply.results[0].reason}


def main():
    node, name, new = sys.argv[1], sys.argv[2], float(sys.argv[3])
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    out = {"before": get(dp, node, name)}
    out["set"] = set_(dp, node, name, new)
    out["after"] = get(dp, node, name)
    out["wrong_type"] = set_(dp, node, name, "wide")
    out["out_of_range"] = set_(dp, node, name, -1.0)
    out["after_bad"] = get(dp, node, name)
    # A parameter the node reads only at start-up.
    out["start_up_only"] = set_(dp, node, "frame_rate_hz", 500.0)
    out["frame_rate_after"] = get(dp, node, "frame_rate_hz")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
