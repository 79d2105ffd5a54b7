"""ROS 2 launch file: the three Corti nodes, optionally per ear.

    ros2 launch launch/corti.launch.py                       # one set in /
    ros2 launch launch/corti.launch.py ears:=left,right      # one set per ear
    ros2 launch launch/corti.launch.py params_file:=my.yaml  # over params/corti.yaml

The binaries (corti_stimulus, corti_cochlea, corti_readout) are found on PATH
(`cargo install --path ros`) or in CORTI_BIN.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch.actions import ExecuteProcess

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULTS = os.path.join(HERE, "..", "params", "corti.yaml")


def _nodes(context):
    ears = [e for e in LaunchConfiguration("ears").perform(context).split(",") if e]
    params = LaunchConfiguration("params_file").perform(context)
    bin_dir = os.environ.get("CORTI_BIN", "")
    actions = []
    for ear in ears or ["/"]:
        ns = "/" + ear.strip("/")
        for exe in ("corti_cochlea", "corti_stimulus", "corti_readout"):
            cmd = [os.path.join(bin_dir, exe) if bin_dir else exe, "--ros-args", "-r", f"__ns:={ns}",
                   "--params-file", DEFAULTS]
            if params:
                cmd += ["--params-file", params]
            actions.append(ExecuteProcess(cmd=cmd, output="screen", name=f"{exe}{ns.replace('/', '_')}"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("ears", default_value="", description="namespaces, e.g. left,right"),
        DeclareLaunchArgument("params_file", default_value="", description="parameters over the defaults"),
        OpaqueFunction(function=_nodes),
    ])
