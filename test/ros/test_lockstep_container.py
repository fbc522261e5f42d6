"""gearbox_sim and the example controller composed in one process for lockstep
(ros/lockstep_container.py): the controller answers each state in gearbox_sim's thread, with
no executor spinning; the container's command line refuses what it cannot run."""
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from pgbox_msgs.srv import Step  # noqa: E402

from pgbox_sim.model.config_files import config_path  # noqa: E402
from pgbox_sim.ros.gearbox_node import GearboxSimNode  # noqa: E402
from pgbox_sim.ros.lockstep_container import Companion, split_arguments  # noqa: E402
from pgbox_sim.ros.shift_controller_node import ShiftControllerNode  # noqa: E402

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


def test_the_composed_controller_answers_every_state_in_the_nodes_thread(context):
    """A ~/step of 200 ticks called directly, nothing spinning: each tick waits for the
    controller's reply to the state before (lockstep_reply_timeout 5 s), which only the
    companion's polls in the node's own thread can give; every state is handled once."""
    gearbox = GearboxSimNode(context=context, cli_args=GEARBOX_ARGS, use_global_arguments=False)
    controller = ShiftControllerNode(context=context, cli_args=CONTROLLER_ARGS,
                                     use_global_arguments=False)
    try:
        companion = Companion(controller)
        handled = []
        companion.poll = lambda: handled.append(controller.poll_queued())
        gearbox.lockstep_companions.append(companion)
        response = gearbox._on_step(Step.Request(ticks=200), Step.Response())
        assert response.success, response.message
        assert sum(handled) == 200 and abs(response.sim_time - 0.2) < 1e-9
        # the reply to the call's last state was sent in the call (in Fast DDS it is there
        # already: a writer hands its sample to a reader of the same process in its call)
        end = time.monotonic() + 2.0
        while not gearbox._replies.ready() and time.monotonic() < end:
            gearbox._intake.take()
        assert gearbox._replies.due() == pytest.approx(0.2) and gearbox._replies.ready()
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


@pytest.mark.parametrize("argv, words", [
    (["--ros-args", "-p", "clock_mode:=lockstep"], ["--controller", "0 times"]),
    (["--ros-args", "--controller", "--ros-args"], ["clock_mode", "not given"]),
    (["--ros-args", "-p", "clock_mode:=realtime", "--controller"], ["clock_mode", "realtime"]),
])
def test_the_containers_command_line_refuses_what_it_cannot_run(argv, words):
    with pytest.raises(SystemExit) as err:
        split_arguments(argv)
    assert all(w in str(err.value) for w in words), err.value
    proc = subprocess.run([sys.executable, "-m", "pgbox_sim.ros.lockstep_container", *argv],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout.count("\n") == 1, (proc.stdout, proc.stderr)
    assert all(w in proc.stdout for w in words), proc.stdout
