"""Print the suite's outputs as they arrive (rclpy): characteristic place (with the place
error when the stimulus is known), the best neural channel, and cochlea status.

    colcon build --packages-select corti_msgs && source install/setup.bash
    python3 examples/rclpy/listen.py [NAMESPACE]
"""

import sys

import rclpy
from rclpy.node import Node

from corti_msgs.msg import CharacteristicPlace, CochleaStatus, NeuralDrive


def place(p):
    known = p.stimulus_frequency == p.stimulus_frequency  # NaN when unknown
    error = f", {p.place_error * 1e3:+.3f} mm from {p.stimulus_frequency:.0f} Hz" if known else ""
    print(f"stream {p.stream_id}: {p.peak_position * 1e3:7.3f} mm, CF {p.characteristic_frequency:7.0f} Hz{error}")


def drive(d):
    if d.rate:
        k = max(range(len(d.rate)), key=lambda i: d.rate[i])
        print(f"stream {d.stream_id}: best channel CF {d.characteristic_frequency[k]:.0f} Hz at "
              f"{d.rate[k]:.0f} spikes/s ({d.header.frame_id})")


def main():
    ns = sys.argv[1] if len(sys.argv) > 1 else "/"
    rclpy.init()
    node = Node("corti_listen", namespace=ns)
    node.create_subscription(CharacteristicPlace, "characteristic_place", place, 10)
    # 1 kHz frames: print every 100th.
    count = [0]

    def every_100th(d):
        count[0] += 1
        if count[0] % 100 == 0:
            drive(d)

    node.create_subscription(NeuralDrive, "neural_drive", every_100th, 1000)
    node.create_subscription(
        CochleaStatus, "cochlea/status",
        lambda s: print(f"cochlea {s.state}: step {s.step_index}, x{s.real_time_factor:.2f} real time, "
                        f"{s.samples_rejected} rejected, {s.gaps_detected} gaps, {s.samples_lost} samples lost"),
        10)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
