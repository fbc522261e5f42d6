"""gearbox_sim and the example shift_controller under one namespace (full ROS 2 Jazzy install).

    ros2 launch pgbox_sim gearbox_loop.launch.py namespace:=/pgbox clock_mode:=realtime
    ros2 launch pgbox_sim gearbox_loop.launch.py record:=true      # plus ros2 bag record

Both nodes read their parameter files from the package's config/params/; launch arguments
override the clock mode and the initial gear.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

TOPICS = ["state", "clutch_pressures", "input_torque", "load_torque", "gear_request",
          "shift_status", "shift_quality"]


def generate_launch_description():
    params = os.path.join(get_package_share_directory("pgbox_sim"), "config", "params")
    ns = LaunchConfiguration("namespace")
    mode = LaunchConfiguration("clock_mode")
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="/pgbox"),
        DeclareLaunchArgument("clock_mode", default_value="realtime",
                              description="realtime | sim_time | lockstep"),
        DeclareLaunchArgument("initial_gear", default_value="1"),
        DeclareLaunchArgument("record", default_value="false",
                              description="also run ros2 bag record (MCAP) of the loop"),
        Node(package="pgbox_sim", executable="gearbox_sim", namespace=ns, output="screen",
             parameters=[os.path.join(params, "gearbox_sim.yaml"),
                         {"clock_mode": mode,
                          "initial_gear": LaunchConfiguration("initial_gear")}]),
        Node(package="pgbox_sim", executable="shift_controller", namespace=ns, output="screen",
             parameters=[os.path.join(params, "shift_controller.yaml"),
                         {"reply_every_state": PythonExpression(["'", mode, "' == 'lockstep'"])}]),
        ExecuteProcess(
            condition=IfCondition(LaunchConfiguration("record")),
            cmd=["ros2", "bag", "record", "-s", "mcap", "/diagnostics"] +
                [PythonExpression(["'", ns, "/", t, "'"]) for t in TOPICS],
            output="screen"),
    ])
