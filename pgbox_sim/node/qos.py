"""QoS profiles of the pgbox_sim topics, shared by the nodes, the recorder and the clients."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# State stream: reliable, so `ros2 bag record` and a reliable controller get every state, with
# a deep queue (5 s at 1 kHz) so a subscriber slowed down for a while (a recorder on a loaded
# machine) does not lose samples.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# Commands: reliable, and only the newest matters (a queue of stale set-points is useless).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)
# Events and reports: reliable and deep, so a recorder or a test gets every one.
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE)
# /clock of a vehicle simulation.
CLOCK_QOS = QoSProfile(depth=100)
