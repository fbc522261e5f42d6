"""A minimal black-box controller as a ROS 2 node, the way a user writes one (rclpy, its own
executor): it answers every state with pressures for the elements locked in the first state
it sees (2 MPa), stamped with that state's stamp, and never answers a gear request. The test
bench starts it with ``controller: {command: [python, holding_node.py]}``.

    python holding_node.py [--ros-args -r __ns:=/ns]
"""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pgbox_msgs.msg import ClutchPressures, GearboxState
from pgbox_sim.node.qos import COMMAND_QOS, STATE_QOS


class HoldingNode(Node):
    def __init__(self):
        super().__init__("holding_controller")
        self.pub = self.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
        self.create_subscription(GearboxState, "state", self.on_state, STATE_QOS)
        self.hold = None

    def on_state(self, msg):
        if self.hold is None:
            self.hold = ClutchPressures(name=list(msg.clutch_name),
                                        pressure=[2.0e6 if on else 0.0 for on in msg.clutch_locked])
        self.hold.header.stamp = msg.header.stamp   # the state this answers
        self.pub.publish(self.hold)


def main():
    rclpy.init(args=sys.argv)
    node = HoldingNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
