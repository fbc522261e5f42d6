"""gearbox_sim and the example controller composed in one process, for lockstep.

Usage::

    python -m pgbox_sim.controller_node.lockstep_container [gearbox_sim's --ros-args ...] \\
        --controller [shift_controller's --ros-args ...]

Both are the same ROS 2 nodes as when they run as processes of their own (the same names,
topics, services and parameters, each with its own arguments); what composing changes is the
cost of a tick. A lockstep tick waits for the controller's reply to the state before;
between two processes that is a round trip through the middleware, two wake-ups of a
receiving thread and a Python thread each, about 0.25 ms of wall time and 0.3 ms of CPU even
for an empty message on this project's VM (``python -m benchmarks.testbench.bench_lockstep``,
docs/measured.md). In one process gearbox_sim hands each state it has published to the
controller in its own thread (``GearboxSimNode.lockstep_companions``), and the controller's
reply is there when it returns: no wake-up at all.

Messages between the two go as rclcpp's intra-process communication sends them: directly.
The state is still published (the bench and any other subscriber get it through the
middleware; the controller's own subscription of it, in the graph as before, is not taken),
and the controller hands its ``clutch_pressures`` and ``torque_reduction`` to gearbox_sim
while gearbox_sim's subscription is the only one, and publishes them as before once another
node subscribes (gearbox_sim then takes them from the middleware). Either way gearbox_sim
reads them with its own reader and handles them as taken ones: the same bytes, the same
checks, the same run (``test/testbench/test_suite_ros.py`` compares the bags with those of
separate processes).

Between ``~/step`` calls the controller takes what comes (gear requests, the driver's
inputs) every :data:`IDLE_POLL_S`: the executor wakes at once for a call, but each of its
waits costs about 0.5 ms of CPU with the two nodes' services, so it waits no more often than
that (a gear request between calls is answered within it; the inputs a call awaits are taken
when it comes). The container runs lockstep only: in realtime the
controller must keep up with the node's own clock, as a process of its own does.
"""
import sys

from rclpy.executors import SingleThreadedExecutor

from ..node.gearbox_node import GIL_SWITCH_INTERVAL_S, GearboxSimNode
from ..node.node_main import exit_if_help, run_nodes
from .shift_controller_node import ShiftControllerNode

IDLE_POLL_S = 0.01   # [s] between ~/step calls: how often the controller takes what came
SPLIT = "--controller"  # the argument between the two nodes' arguments
#: states given to the middleware at a time (and the rest of a ~/step call's before its
#: answer): the controller has each handed over as its tick ends, the bench and a recorder
#: in other processes get them in bursts (GearboxSimNode.publish_states_in_blocks)
STATE_BLOCK_TICKS = 20


def split_arguments(argv):
    """gearbox_sim's and shift_controller's arguments from the command line `argv` (without
    the program): ``([...], [...])``; SystemExit naming what is wrong (gearbox_sim's must
    give ``-p clock_mode:=lockstep``)."""
    if argv.count(SPLIT) != 1:
        raise SystemExit(f"lockstep_container: {SPLIT}: expected once, between gearbox_sim's "
                         f"and shift_controller's arguments, found {argv.count(SPLIT)} times")
    k = argv.index(SPLIT)
    gearbox_args = argv[:k]
    modes = [a.partition(":=")[2] for a in gearbox_args if a.startswith("clock_mode:=")]
    if not modes or modes[-1] != "lockstep":
        raise SystemExit(f"lockstep_container: clock_mode: {modes[-1] if modes else 'not given'}"
                         f": the container runs lockstep only; give gearbox_sim "
                         f"-p clock_mode:=lockstep (in realtime run the nodes as processes of "
                         f"their own)")
    return gearbox_args, argv[k + 1:]


class Companion:
    """The controller as gearbox_sim's lockstep companion: ``state(msg)`` handles a state
    handed over, ``poll()`` takes and handles the inputs that have come to it; ``taken``
    counts its messages by topic; ``not_ready()`` says what holds the clock (its
    start_after_subscribers), or None."""

    def __init__(self, controller):
        self.state = controller.on_handed_state
        self.poll = controller.poll_queued
        self.taken = controller.taken
        self.not_ready = controller.unmatched_writers   # None, or what holds the clock


def compose(gearbox, controller):
    """Make `controller` `gearbox`'s lockstep companion: the states handed to it, its
    replies handed back while no other node subscribes them."""
    controller.hand_states()
    controller.reply_sink = gearbox.hand_over
    gearbox.lockstep_companions.append(Companion(controller))
    gearbox.publish_states_in_blocks(STATE_BLOCK_TICKS)


def make_nodes(gearbox_args, controller_args):
    """A ``make_nodes(keep)`` for :func:`~pgbox_sim.node.node_main.run_nodes`: gearbox_sim,
    then the controller, each with its own arguments only."""
    def make(keep):
        gearbox = GearboxSimNode(cli_args=gearbox_args, use_global_arguments=False)
        keep(gearbox)
        controller = ShiftControllerNode(cli_args=controller_args, use_global_arguments=False)
        keep(controller)
        if controller.executor_kind != "inline":
            raise SystemExit("lockstep_container: the controller's executor: expected polled "
                             "(the container takes its messages for it)")
        compose(gearbox, controller)
    return make


def spin(nodes):
    """One thread for both: the executor serves the services (``~/step`` ticks there) and
    the timers; between its wake-ups the controller takes what came."""
    gearbox, controller = nodes
    executor = SingleThreadedExecutor()
    executor.add_node(gearbox)
    executor.add_node(controller)
    context = gearbox.context
    while context.ok():
        executor.spin_once(timeout_sec=IDLE_POLL_S)
        controller.poll_queued()


USAGE = """
usage: python -m pgbox_sim.controller_node.lockstep_container [gearbox_sim's --ros-args ...]
           --controller [shift_controller's --ros-args ...]

gearbox_sim (given -p clock_mode:=lockstep) and the example controller as two nodes of one
process, for lockstep (docs/node.md).
"""


def main(argv=None):
    """Entry point of the container."""
    argv = sys.argv[1:] if argv is None else list(argv)
    exit_if_help(argv, USAGE)
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    try:
        gearbox_args, controller_args = split_arguments(argv)
    except SystemExit as exc:
        print(exc, flush=True)
        raise SystemExit(2) from None
    run_nodes(make_nodes(gearbox_args, controller_args), spin, args=[sys.argv[0]])


if __name__ == "__main__":
    main()
