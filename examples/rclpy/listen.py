"""Print the suite's outputs as they arrive (rclpy): characteristic place and cochlea status.

    colcon build --packages-select corti_msgs && source install/setup.bash
    python3 examples/rclpy/listen.py [NAMESPACE]
"""

import sys

import rclpy
from rclpy.node import Node

from corti_msgs.msg import CharacteristicPlace, CochleaStatus


def main():
    ns = sys.argv[1] if len(sys.argv) > 1 else "/"
    rclpy.init()
    node = Node("corti_listen", namespace=ns)
    node.create_subscription(
        CharacteristicPlace, "characteristic_place",
        lambda p: print(f"stream {p.stream_id}: {p.peak_position * 1e3:7.3f} mm, CF {p.characteristic_frequency:7.0f} Hz"),
        10)
    node.create_subscription(
        CochleaStatus, "cochlea/status",
        lambda s: print(f"cochlea {s.state}: step {s.step_index}, x{s.real_time_factor:.2f} real time, "
                        f"{s.samples_rejected} rejected, {s.gaps_detected} gaps"),
        10)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
