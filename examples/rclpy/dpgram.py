"""Measure a DP-gram over DDS (rclpy): DPOAE primaries from the stimulus node, the cochlea's
DP of each stream, and the ear-canal pressure it publishes.

The cochlea needs the two-port middle ear (it then publishes `otoacoustic_emission` and
`dpoae`):

    colcon build --packages-select corti_msgs && source install/setup.bash
    corti_cochlea --ros-args -p middle_ear:=two_port &
    corti_stimulus --ros-args -p pace:=as_fast_as_possible &
    python3 examples/rclpy/dpgram.py 65 55 1000 1500 2000 3000 4000

Arguments: L1 and L2 in dB re 20 uPa amplitude in the ear canal (default 65 55), then the f2
values in Hz (default 1000 to 6000 Hz in quarter octaves). Prints one line per f2.
"""

import sys

import rclpy
from rclpy.node import Node

from corti_msgs.msg import DpoaeResult, OtoacousticEmission, StimulusSpec
from corti_msgs.srv import PlayStimulus


def main():
    l1 = float(sys.argv[1]) if len(sys.argv) > 1 else 65.0
    l2 = float(sys.argv[2]) if len(sys.argv) > 2 else 55.0
    f2s = [float(f) for f in sys.argv[3:]] or [1000.0 * 2 ** (k / 4) for k in range(11)]
    rclpy.init()
    node = Node("dpgram")
    client = node.create_client(PlayStimulus, "stimulus/play")
    if not client.wait_for_service(timeout_sec=10.0):
        raise SystemExit("stimulus/play is not available: are the Corti nodes running?")
    results, blocks = [], []
    node.create_subscription(DpoaeResult, "dpoae", results.append, 100)
    node.create_subscription(OtoacousticEmission, "otoacoustic_emission", blocks.append, 1000)
    print("  f2 Hz   f1 Hz  2f1-f2 Hz  Ldp dB  floor dB  SNR dB  steady  ear-canal samples")
    for f2 in f2s:
        f1 = round(f2 / 1.22 / 20.0) * 20.0
        spec = StimulusSpec(kind=StimulusSpec.DPOAE, frequency=f1, frequency2=f2, level_db_spl=l1,
                            level2_db_spl=l2, duration=0.2, ramp_duration=0.01)
        future = client.call_async(PlayStimulus.Request(stimulus=spec))
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        reply = future.result()
        if reply is None or not reply.accepted:
            raise SystemExit(f"f2 {f2:.0f}: rejected: {reply.message if reply else 'no reply'}")
        end = node.get_clock().now().nanoseconds + 60e9
        mine = []
        while not mine and node.get_clock().now().nanoseconds < end:
            rclpy.spin_once(node, timeout_sec=0.1)
            mine = [r for r in results if r.stream_id == reply.stream_id]
        if not mine:
            raise SystemExit(f"f2 {f2:.0f}: no dpoae result (is the cochlea's middle_ear two_port?)")
        r = mine[0]
        samples = sum(len(b.pressure) for b in blocks if b.stream_id == reply.stream_id)
        print(f"{r.f2:7.0f} {r.f1:7.0f} {r.fdp:10.0f} {r.ldp_db:7.1f} {r.noise_floor_db:9.1f} "
              f"{r.snr_db:7.1f}  {'yes' if r.steady else 'NO':>6} {samples:8d}")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
