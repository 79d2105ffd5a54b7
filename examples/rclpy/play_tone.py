"""Play a tone through the stimulus node and print where it lands (rclpy).

    colcon build --packages-select corti_msgs && source install/setup.bash
    ros2 launch launch/corti.launch.py &      # or start corti_stimulus, corti_cochlea, corti_readout
    python3 examples/rclpy/play_tone.py 1000 10

Arguments: frequency in Hz, level in dB SPL (default 1000 Hz, 10 dB).
"""

import sys

import rclpy
from rclpy.node import Node

from corti_msgs.msg import CharacteristicPlace, StimulusSpec
from corti_msgs.srv import PlayStimulus


def main():
    freq = float(sys.argv[1]) if len(sys.argv) > 1 else 1000.0
    level = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
    rclpy.init()
    node = Node("play_tone")
    client = node.create_client(PlayStimulus, "stimulus/play")
    if not client.wait_for_service(timeout_sec=10.0):
        raise SystemExit("stimulus/play is not available: are the Corti nodes running?")
    places = []
    node.create_subscription(CharacteristicPlace, "characteristic_place", places.append, 10)
    spec = StimulusSpec(kind=StimulusSpec.TONE, frequency=freq, level_db_spl=level, duration=0.1,
                        ramp_duration=0.0025)
    future = client.call_async(PlayStimulus.Request(stimulus=spec))
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    reply = future.result()
    if reply is None or not reply.accepted:
        raise SystemExit(f"rejected: {reply.message if reply else 'no reply'}")
    stream = reply.stream_id
    end = node.get_clock().now().nanoseconds + 5e9
    while node.get_clock().now().nanoseconds < end:
        rclpy.spin_once(node, timeout_sec=0.1)
        mine = [p for p in places if p.stream_id == stream]
        if len(mine) >= 10:
            break
    mine = [p for p in places if p.stream_id == stream]
    if not mine:
        raise SystemExit("no characteristic place arrived")
    p = mine[-1]
    print(f"{freq:.0f} Hz: peak at {p.peak_position * 1e3:.3f} mm from the base, "
          f"CF there {p.characteristic_frequency:.0f} Hz")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
