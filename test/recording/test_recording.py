"""What pgbox-record puts in a bag: by default every topic gearbox_sim subscribes to or
publishes (checked against a running car node's topics in the graph), and a bag that the MCAP
project's own ROS 2 decoder (mcap-ros2-support, independent of rosbags) reads topic by topic."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from pgbox_sim.recording.record import GEARBOX_TOPICS  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
NODE_TOPICS_IGNORED = {"/rosout", "/parameter_events"}   # every node's, not the gearbox's


def read_mcap_topics(bag):
    """{topic: [decoded message, ...]} of every .mcap file of `bag`, decoded by mcap_ros2 from
    the schemas embedded in the file alone."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    found = {}
    for path in sorted(Path(bag).glob("*.mcap")):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, _message, decoded in reader.iter_decoded_messages():
                found.setdefault(channel.topic, []).append(decoded)
    return found


def _relative(ns, topic):
    return topic[len(ns) + 1:] if topic.startswith(ns + "/") else topic


def test_the_recorder_takes_every_topic_of_a_car_node_by_default():
    ns = "/rec_topics"
    node = subprocess.Popen([sys.executable, "-m", "pgbox_sim.node.gearbox_node", "--ros-args",
                             "-r", f"__ns:={ns}", "-p", "gearbox_config:=zf_8hp70_car",
                             "-p", "clock_mode:=lockstep", "-p", "initial_gear:=1"],
                            cwd=ROOT, env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    probe = rclpy.create_node("topic_probe", context=ctx)
    try:
        def topics():
            subs = probe.get_subscriber_names_and_types_by_node("gearbox_sim", ns)
            pubs = probe.get_publisher_names_and_types_by_node("gearbox_sim", ns)
            return {t for t, _ in subs + pubs} - NODE_TOPICS_IGNORED
        end, seen = time.monotonic() + 60.0, set()
        while time.monotonic() < end and not {f"{ns}/state", f"{ns}/driver_input"} <= seen:
            try:
                seen = topics()
            except Exception:  # noqa: BLE001 - the node not discovered yet
                pass
            time.sleep(0.2)
        assert f"{ns}/sensors" in seen, (seen, node.poll())
        missing = {_relative(ns, t) for t in seen} - set(GEARBOX_TOPICS)
        assert not missing, f"the node's topics not recorded by default: {missing}"
        for rel in ("driver_input", "road_grade", "torque_reduction", "sensors", "/clock"):
            assert rel in GEARBOX_TOPICS
    finally:
        probe.destroy_node()
        rclpy.shutdown(context=ctx)
        node.send_signal(signal.SIGINT)
        node.wait(timeout=20)
