"""Asks a stimulus node to play sound files over `stimulus/play`, from Cyclone DDS (PyPI
`cyclonedds`), with the Fast DDS ("Enhanced") service mapping as rmw_fastrtps uses.

Usage: cyclone_play.py NODE_NAMESPACE URI [URI ...]

Prints one JSON object per line: the uri, whether it was accepted and the reply's message.
Run it only inside a private network namespace.
"""

import json
import os
import sys

from cyclonedds.domain import DomainParticipant

from cyclone_params import call
from ros_idl import PlayRequest, PlayResponse, StimulusSpec

WAV_FILE = 6


def main():
    ns = sys.argv[1].rstrip("/")
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    for uri in sys.argv[2:]:
        spec = StimulusSpec(kind=WAV_FILE, frequency=0.0, frequency2=0.0, level_db_spl=0.0, level2_db_spl=0.0, phase=0.0,
                            duration=0.02, ramp_duration=0.0, delay=0.0, uri=uri, bag_topic="",
                            start_offset=0.0, gain_db=0.0, loop=False)
        reply = call(dp, f"{ns}/stimulus", "play", PlayRequest, PlayResponse, PlayRequest(spec))
        print(json.dumps({"uri": uri, "accepted": reply.accepted, "message": reply.message}), flush=True)


if __name__ == "__main__":
    main()
