"""Commands taken by the loop (CommandIntake): no executor sees them, they come in the order
sent, at most a queue's depth per take, malformed bytes and unmatched publishers are reported."""
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from pgbox_msgs.msg import ClutchPressures  # noqa: E402
from pgbox_sim.node.command_intake import CommandIntake  # noqa: E402
from pgbox_sim.node.qos import COMMAND_QOS  # noqa: E402


@pytest.fixture
def nodes():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    taker = rclpy.create_node("intake_taker", context=ctx)
    sender = rclpy.create_node("intake_sender", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(taker)
    yield taker, sender, executor
    executor.shutdown()
    sender.destroy_node()
    taker.destroy_node()
    rclpy.shutdown(context=ctx)


def _until(predicate, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def test_commands_wait_for_take_in_order_a_queue_depth_at_a_time(nodes):
    taker, sender, executor = nodes
    intake = CommandIntake(taker, max_per_tick=COMMAND_QOS.depth, refresh_s=0.0)
    got = []
    intake.subscribe(ClutchPressures, "cp", lambda m, i: got.append(
        (m.pressure[0], i["publication_sequence_number"])), COMMAND_QOS)
    pub = sender.create_publisher(ClutchPressures, "cp", COMMAND_QOS)
    assert _until(lambda: pub.get_subscription_count() == 1)
    for k in range(15):
        pub.publish(ClutchPressures(name=["F1"], pressure=[float(k)]))
    time.sleep(0.3)
    executor.spin_once(timeout_sec=0.2)   # the executor does not take them
    assert got == []
    assert intake.take() == COMMAND_QOS.depth
    # keep-last 10: the newest ten, oldest first, with their sequence numbers
    assert got == [(float(k), k + 1) for k in range(5, 15)]
    assert intake.take() == 0
    intake.destroy()


def test_malformed_bytes_are_reported_with_their_info_and_the_rest_taken(nodes):
    taker, sender, _ = nodes
    intake = CommandIntake(taker, max_per_tick=10, refresh_s=0.0)
    got, bad = [], []
    intake.subscribe(ClutchPressures, "cp_bad", lambda m, i: got.append(m.name),
                     COMMAND_QOS, malformed=lambda exc, info: bad.append((exc.kind, str(exc))))
    pub = sender.create_publisher(ClutchPressures, "cp_bad", COMMAND_QOS)
    assert _until(lambda: pub.get_subscription_count() == 1)
    whole = serialize_message(ClutchPressures(name=["F2"], pressure=[1.0]))
    pub.publish(whole[:-6])   # raw bytes, cut inside the pressure
    pub.publish(whole)
    assert _until(lambda: (intake.take(), len(got) + len(bad) == 2)[1])
    assert bad and bad[0][0] == "malformed" and "ClutchPressures.pressure" in bad[0][1]
    assert got == [["F2"]]
    intake.destroy()


def test_a_publisher_whose_qos_does_not_match_is_reported(nodes):
    taker, sender, _ = nodes
    intake = CommandIntake(taker, max_per_tick=10)
    intake.subscribe(ClutchPressures, "cp_qos", lambda m, i: None, COMMAND_QOS)
    assert intake.unmatched() == {}
    sender.create_publisher(ClutchPressures, "cp_qos",
                            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert _until(lambda: intake.unmatched() == {"/cp_qos": 1})
    intake.destroy()
