"""gearbox_sim and the example controller composed in one process for lockstep
(controller_node/lockstep_container.py): the controller answers each state in gearbox_sim's thread, with
no executor spinning; the container's command line refuses what it cannot run."""
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from pgbox_msgs.srv import Step  # noqa: E402

from pgbox_sim.model.config_files import config_path  # noqa: E402
from pgbox_sim.node.gearbox_node import GearboxSimNode  # noqa: E402
from pgbox_sim.controller_node.lockstep_container import compose, split_arguments  # noqa: E402
from pgbox_sim.controller_node.shift_controller_node import ShiftControllerNode  # noqa: E402

NS = "/composed_test"
GEARBOX_ARGS = ["--ros-args", "-r", f"__ns:={NS}", "-p", "gearbox_config:=zf_8hp70_car",
                "-p", "clock_mode:=lockstep", "-p", "lockstep_reply_timeout:=5.0",
                "-p", "lockstep_input_timeout:=0.5",
                "-p", "initial_gear:=1", "-p", "initial_engine_speed:=78.5",
                "-p", "initial_brake:=1.0", "-p", "holding_pressure:=1600000.0"]
CONTROLLER_ARGS = ["--ros-args", "-r", f"__ns:={NS}",
                   "--params-file", str(config_path("params", "shift_controller.yaml")),
                   "--params-file", str(config_path("params", "zf_8hp70_car",
                                                    "shift_controller.yaml")),
                   "-p", "reply_every_state:=true"]


def _composed(context):
    gearbox = GearboxSimNode(context=context, cli_args=GEARBOX_ARGS, use_global_arguments=False)
    controller = ShiftControllerNode(context=context, cli_args=CONTROLLER_ARGS,
                                     use_global_arguments=False)
    compose(gearbox, controller)
    companion = gearbox.lockstep_companions[-1]
    handled = []
    handed = companion.state
    companion.state = lambda msg: (handled.append(msg), handed(msg))
    return gearbox, controller, companion, handled


def test_the_composed_controller_answers_every_state_in_the_nodes_thread(context):
    """A ~/step of 200 ticks called directly, nothing spinning: each tick waits for the
    controller's reply to the state before (lockstep_reply_timeout 5 s), which only the
    companion in the node's own thread can give; every state is handed over and handled
    once, and every reply handed back (nothing else subscribes them)."""
    gearbox, controller, companion, handled = _composed(context)
    try:
        response = gearbox._on_step(Step.Request(ticks=200), Step.Response())
        assert response.success, response.message
        assert len(handled) == 200 and abs(response.sim_time - 0.2) < 1e-9
        # the reply to the call's last state came back in the call
        assert gearbox._replies.due() == pytest.approx(0.2) and gearbox._replies.ready()
        assert gearbox._tallies["clutch_pressures"].taken == 200
        assert controller.pressure_pub.get_subscription_count() == 1   # gearbox_sim's
        # the controller's state subscription is in the graph, its copies not taken
        assert controller.poll_queued() == 0
        # an input the step names is awaited on the companion's subscription too
        assert companion.taken == {"gear_request": 0, "driver_input": 0}
        companion.taken["driver_input"] = -1   # as if the bench's message had not come yet
        response = gearbox._on_step(Step.Request(ticks=1, awaited_topics=["driver_input"],
                                                 awaited_counts=[0]), Step.Response())
        assert not response.success and "driver_input" in response.message
        assert "-1 taken" in response.message
    finally:
        controller.destroy_node()
        gearbox.destroy_node()


def test_the_states_go_to_the_middleware_in_blocks_and_all_before_the_answer(context):
    """Composed, the states are handed over as each tick ends and published STATE_BLOCK_TICKS
    at a time, the rest of a call's before it answers: every one, in order, the bytes
    handed over; a node whose controller is not a companion refuses to publish that way."""
    from pgbox_sim.controller_node.lockstep_container import STATE_BLOCK_TICKS
    gearbox, controller, companion, handled = _composed(context)
    published = []   # (states handed over by then, the bytes)
    publish = gearbox._publish_handle
    gearbox._publish_handle = lambda data: (published.append((len(handled), data)),
                                            publish(data))
    alone = GearboxSimNode(context=context, cli_args=GEARBOX_ARGS[:2] + ["__ns:=/alone"]
                           + GEARBOX_ARGS[3:], use_global_arguments=False)
    try:
        ticks = 2 * STATE_BLOCK_TICKS + 5
        response = gearbox._on_step(Step.Request(ticks=ticks), Step.Response())
        assert response.success, response.message
        assert [data for _, data in published] == handled and len(handled) == ticks
        # a block goes out as its last tick ends, before that state is handed over; the
        # call's last five before the answer
        by_then = [n for n, _ in published]
        assert by_then == ([STATE_BLOCK_TICKS - 1] * STATE_BLOCK_TICKS
                           + [2 * STATE_BLOCK_TICKS - 1] * STATE_BLOCK_TICKS + [ticks] * 5)
        assert gearbox._pending_states == []
        with pytest.raises(ValueError, match="composed controller"):
            alone.publish_states_in_blocks(10)
        with pytest.raises(ValueError, match="ticks: 0"):
            gearbox.publish_states_in_blocks(0)
    finally:
        alone.destroy_node()
        controller.destroy_node()
        gearbox.destroy_node()


def test_replies_are_published_once_another_node_subscribes_them(context):
    """Handed over while gearbox_sim's subscription is their only one; once another node
    subscribes clutch_pressures (and the route is counted again, REPLY_ROUTE_S later) the
    controller publishes them as a process of its own does: that node gets every one, and
    gearbox_sim takes each once, from the middleware (none handed over as well)."""
    from pgbox_msgs.msg import ClutchPressures

    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from pgbox_sim.node.polled import polled_subscription, take_queued
    from pgbox_sim.controller_node.shift_controller_node import REPLY_ROUTE_S
    gearbox, controller, companion, handled = _composed(context)
    handed = []
    sink = controller.reply_sink
    controller.reply_sink = lambda topic, data: (handed.append(topic), sink(topic, data))
    observer = rclpy.create_node("observer", namespace=NS, context=context)
    try:
        response = gearbox._on_step(Step.Request(ticks=10), Step.Response())
        assert response.success, response.message
        assert handed == ["clutch_pressures"] * 10
        sub = polled_subscription(observer, ClutchPressures, "clutch_pressures",
                                  QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        end = time.monotonic() + 10.0
        while controller.pressure_pub.get_subscription_count() < 2 and time.monotonic() < end:
            time.sleep(0.01)
        assert controller.pressure_pub.get_subscription_count() == 2
        time.sleep(REPLY_ROUTE_S)
        response = gearbox._on_step(Step.Request(ticks=100), Step.Response())
        assert response.success, response.message
        assert len(handled) == 110 and len(handed) == 10
        # the reply to the call's last state is queued for the next tick's take
        assert gearbox._tallies["clutch_pressures"].taken == 109
        gearbox._intake.take()
        assert gearbox._tallies["clutch_pressures"].taken == 110 and gearbox._replies.ready()
        seen = []
        end = time.monotonic() + 5.0
        while len(seen) < 100 and time.monotonic() < end:
            seen += [m for m, _ in take_queued(sub, 1000)]
            time.sleep(0.01)
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in seen]
        assert stamps == pytest.approx([(k + 11) * 1e-3 for k in range(100)], abs=1e-9)
    finally:
        observer.destroy_node()
        controller.destroy_node()
        gearbox.destroy_node()


def test_the_clock_waits_for_the_controllers_writers_to_match(context):
    """start_after_subscribers: 1 on the composed controller: ~/step answers 'not started',
    naming the topic, until shift_status and /diagnostics each have a matched subscription
    (a bench's readers); then it steps."""
    from diagnostic_msgs.msg import DiagnosticArray
    from pgbox_msgs.msg import ShiftStatus

    from pgbox_sim.node.qos import EVENT_QOS
    gearbox = GearboxSimNode(context=context, cli_args=GEARBOX_ARGS, use_global_arguments=False)
    controller = ShiftControllerNode(context=context, cli_args=CONTROLLER_ARGS + [
        "-p", "start_after_subscribers:=1"], use_global_arguments=False)
    compose(gearbox, controller)
    bench = rclpy.create_node("bench", namespace=NS, context=context)
    try:
        response = gearbox._on_step(Step.Request(ticks=5), Step.Response())
        assert not response.success and response.message.startswith("not started")
        assert f"{NS}/shift_status" in response.message and "0 of the 1" in response.message
        bench.create_subscription(ShiftStatus, "shift_status", lambda m: None, EVENT_QOS)
        bench.create_subscription(DiagnosticArray, "/diagnostics", lambda m: None, 10)
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            response = gearbox._on_step(Step.Request(ticks=5), Step.Response())
            if response.success:
                break
            time.sleep(0.01)
        assert response.success, response.message
        assert abs(response.sim_time - 0.005) < 1e-9
    finally:
        bench.destroy_node()
        controller.destroy_node()
        gearbox.destroy_node()


@pytest.mark.parametrize("argv, words", [
    (["--ros-args", "-p", "clock_mode:=lockstep"], ["--controller", "0 times"]),
    (["--ros-args", "--controller", "--ros-args"], ["clock_mode", "not given"]),
    (["--ros-args", "-p", "clock_mode:=realtime", "--controller"], ["clock_mode", "realtime"]),
])
def test_the_containers_command_line_refuses_what_it_cannot_run(argv, words):
    with pytest.raises(SystemExit) as err:
        split_arguments(argv)
    assert all(w in str(err.value) for w in words), err.value
    proc = subprocess.run([sys.executable, "-m", "pgbox_sim.controller_node.lockstep_container", *argv],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout.count("\n") == 1, (proc.stdout, proc.stderr)
    assert all(w in proc.stdout for w in words), proc.stdout
