"""The bench's node processes forked from the preloaded server (testbench/preloaded_nodes.py):
each runs as ``python -m MODULE ARGS`` would, with the environment and log given, and is
seen and stopped as a process the bench started itself."""
import os
import signal
import subprocess
import sys

import pytest

rclpy = pytest.importorskip("rclpy")
from pgbox_msgs.srv import Step  # noqa: E402

from pgbox_sim.testbench import preloaded_nodes  # noqa: E402

CONTAINER = [sys.executable, "-m", "pgbox_sim.controller_node.lockstep_container"]
NODE = [sys.executable, "-m", "pgbox_sim.node.gearbox_node"]


def test_only_the_bench_nodes_with_this_interpreter_are_forked(tmp_path):
    assert preloaded_nodes.runs(CONTAINER + ["--controller"])
    assert preloaded_nodes.runs(NODE)
    assert not preloaded_nodes.runs(["python3", "-m", "pgbox_sim.node.gearbox_node"])
    assert not preloaded_nodes.runs([sys.executable, "-m", "pgbox_sim.cli.main"])
    assert not preloaded_nodes.runs(["my_tcu", "--ros-args"])
    with pytest.raises(ValueError, match="my_tcu"):
        preloaded_nodes.start(["my_tcu"], tmp_path / "x.log", os.environ)


def test_bad_arguments_end_the_forked_node_with_status_2_and_one_line(tmp_path):
    log = tmp_path / "container.log"
    proc = preloaded_nodes.start(CONTAINER + ["--ros-args"], log, dict(os.environ))
    assert proc.wait(60) == 2 and proc.returncode == 2 and proc.poll() == 2
    text = log.read_text().strip()
    assert len(text.splitlines()) == 1 and "--controller: expected once" in text


def test_a_forked_node_runs_in_its_environment_and_stops_on_sigint_to_its_group(tmp_path):
    """gearbox_sim forked with a domain id given in `env` only (not the server's, which has
    this process's): its ~/step service is found in that domain under the namespace of its
    arguments; SIGINT to its process group ends it with status 0."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(int(os.environ["ROS_DOMAIN_ID"]) + 100)   # unused by the tests
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    log = tmp_path / "gearbox_sim.log"
    proc = preloaded_nodes.start(
        NODE + ["--ros-args", "-r", "__ns:=/forked", "-p", "clock_mode:=lockstep",
                "-p", "gearbox_config:=zf_8hp70_car"], log, env)
    node = rclpy.create_node("forked_probe", context=context)
    try:
        client = node.create_client(Step, "/forked/gearbox_sim/step")
        assert client.wait_for_service(timeout_sec=60.0), log.read_text()
        assert proc.poll() is None
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(30) == 0
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert "zf_8hp70_car" in log.read_text()
