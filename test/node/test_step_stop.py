"""A lockstep ~/step call that stops early (Step.srv's stop_every, stop_when, stop_values;
node/step_stop.py): gearbox_sim in this process, its ~/step called directly."""
import math

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message  # noqa: E402

from pgbox_msgs.msg import GearboxState  # noqa: E402
from pgbox_msgs.srv import Step  # noqa: E402
from pgbox_sim.node.gearbox_node import GearboxSimNode  # noqa: E402

# the six-speed box in 3rd with the node's default load: its input runs up from 150 rad/s
ARGS = ["--ros-args", "-p", "clock_mode:=lockstep", "-p", "gearbox_config:=six_speed"]


def _node(context, ns, *params):
    node = GearboxSimNode(context=context, cli_args=ARGS[:1] + ["-r", f"__ns:={ns}"] + ARGS[1:]
                          + [a for p in params for a in ("-p", p)], use_global_arguments=False)
    published = []
    publish = node._publish_handle
    node._publish_handle = lambda msg: (published.append(msg), publish(msg))
    return node, published


@pytest.mark.parametrize("serialized", ["true", "false"])
def test_a_call_stops_at_the_first_state_every_n_ticks_meeting_its_conditions(context,
                                                                             serialized):
    """stop_every 10, at_input_speed 160: the call ends at the first of its 10th, 20th, ..
    states whose input is that fast (the one before it, 10 ticks back, was slower), states
    published as bytes or as messages; the answer says how many ticks ran and the time; a
    condition never met runs every tick asked for; a second call counts its 10 ticks from
    its own start."""
    node, published = _node(context, f"/stop_{serialized}", f"publish_serialized:={serialized}")
    try:
        index = node.gearbox.input_index
        request = Step.Request(ticks=1000, stop_every=10, stop_when=["at_input_speed"],
                               stop_values=[160.0])
        response = node._on_step(request, Step.Response())
        assert response.success, response.message
        n = response.ticks
        assert 10 < n < 1000 and n % 10 == 0 and len(published) == n
        assert response.sim_time == pytest.approx(n * 1e-3, abs=1e-9)
        speeds = [node._condition_values(m)[0] for m in published]
        assert speeds[n - 1] >= 160.0 > speeds[n - 11]
        # the values read are the state's own
        state = published[n - 1] if serialized == "false" else \
            deserialize_message(published[n - 1], GearboxState)
        assert node._condition_values(published[n - 1]) == (
            state.speed[index], state.speed[node.gearbox.output_index], None, state.gear)
        # met at once, from a call starting off the 10-tick grid: its own 10th tick
        node._on_step(Step.Request(ticks=3), Step.Response())
        response = node._on_step(request, Step.Response())
        assert response.success and response.ticks == 10
        # never met: every tick
        never = Step.Request(ticks=50, stop_every=10, stop_when=["until_input_below"],
                             stop_values=[1.0])
        response = node._on_step(never, Step.Response())
        assert response.success and response.ticks == 50
    finally:
        node.destroy_node()


@pytest.mark.parametrize("fields, words", [
    ({"stop_every": 10, "stop_when": ["at_warp_speed"], "stop_values": [1.0]},
     ["stop_when", "at_warp_speed", "until_vehicle_below"]),
    ({"stop_every": 10, "stop_when": ["at_input_speed", "until_gear"], "stop_values": [1.0]},
     ["stop_values", "1 values for 2"]),
    ({"stop_every": 10, "stop_when": ["at_input_speed"], "stop_values": [math.nan]},
     ["stop_values", "at_input_speed", "nan"]),
    ({"stop_every": 0, "stop_when": ["at_input_speed"], "stop_values": [1.0]},
     ["stop_when", "stop_every: 0"]),
    ({"stop_every": 10}, ["stop_when", "empty"]),
])
def test_a_malformed_stop_is_refused_naming_the_field_and_counted(context, fields, words):
    node, published = _node(context, "/stop_bad")
    try:
        response = node._on_step(Step.Request(ticks=5, **fields), Step.Response())
        assert not response.success and all(w in response.message for w in words), \
            response.message
        assert response.ticks == 0 and not published and node.sim.t == 0.0
        assert node._rejected == {"step": 1}
        response = node._on_step(Step.Request(ticks=5), Step.Response())   # steps on after it
        assert response.success and response.ticks == 5
    finally:
        node.destroy_node()
