"""The probe that shows a server's answers will come (node/service_replies.py): answered by a
node that is there, sent again each resend interval and given up after its timeout where no
node answers."""
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from pgbox_sim.node.service_replies import probe_answered, reply_probe  # noqa: E402


def test_a_probe_is_answered_by_a_server_and_resent_until_its_timeout_without_one(context):
    server = rclpy.create_node("replies_server", namespace="/replies", context=context)
    client = rclpy.create_node("replies_client", namespace="/replies", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(server)
    executor.add_node(client)
    try:
        def spin_once():
            executor.spin_once(timeout_sec=0.005)
        assert probe_answered(reply_probe(client, "replies_server"), spin_once, 20.0, 1.0)
        nobody = reply_probe(client, "/nowhere/nobody")
        sent = []
        call = nobody.call_async
        nobody.call_async = lambda request: (sent.append(request), call(request))[1]
        t0 = time.monotonic()
        assert not probe_answered(nobody, spin_once, 0.5, 0.1)
        assert 0.5 <= time.monotonic() - t0 < 3.0 and 4 <= len(sent) <= 7
    finally:
        executor.shutdown()
        client.destroy_node()
        server.destroy_node()
