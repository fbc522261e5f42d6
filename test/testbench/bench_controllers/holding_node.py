"""A minimal black-box controller as a ROS 2 node, the way a user writes one (rclpy, its own
executor): it answers every state with pressures for the elements locked in the first state
it sees (2 MPa), stamped with that state's stamp, and never answers a gear request. The test
bench starts it with ``controller: {command: [python, holding_node.py]}``. With
``--wrong-name`` it is wired wrongly: its first element is named ``Z``, which gearbox_sim
refuses.

    python holding_node.py [--wrong-name] [--ros-args -r __ns:=/ns]
"""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pgbox_msgs.msg import ClutchPressures, GearboxState
from pgbox_sim.node.qos import COMMAND_QOS, STATE_QOS


class HoldingNode(Node):
    def __init__(self, wrong_name=False):
        super().__init__("holding_controller")
        self.wrong_name = wrong_name
        self.pub = self.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
        self.create_subscription(GearboxState, "state", self.on_state, STATE_QOS)
        self.hold = None

    def on_state(self, msg):
        if self.hold is None:
            names = list(msg.clutch_name)
            if self.wrong_name:
                names[0] = "Z"
            self.hold = ClutchPressures(name=names,
                                        pressure=[2.0e6 if on else 0.0 for on in msg.clutch_locked])
        self.hold.header.stamp = msg.header.stamp   # the state this answers
        self.pub.publish(self.hold)


def main():
    rclpy.init(args=sys.argv)
    node = HoldingNode(wrong_name="--wrong-name" in sys.argv)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
