"""The node's fault services (node/fault_services.py) from a separate process, as a test rig
drives them: a fault injected is in every state from its start and acts on the plant (a stuck
element's pressure, a dropped-out sensor, lost commands); bad requests are refused with the
reason and counted, the node publishing on; clearing gives the healthy plant back."""
import math
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from pgbox_msgs.msg import SpeedSensors  # noqa: E402
from pgbox_msgs.srv import ClearFaults, InjectFault  # noqa: E402
from pgbox_sim.node.qos import STATE_QOS  # noqa: E402
from test_node import node_factory  # noqa: E402,F401  (the fixture)

CAR = ("clock_mode:=lockstep", "gearbox_config:=zf_8hp70_car", "initial_gear:=3",
       "initial_input_speed:=160.7", "initial_output_speed:=76.4",
       "initial_engine_speed:=165.0", "holding_pressure:=1.6e6", "start_after_subscribers:=1")


def _call(ctl, client, request):
    res = ctl.call(client, request)
    assert res is not None, f"{client.srv_name} did not answer"
    return res


def _step(ctl, ticks):
    end = time.monotonic() + 20.0   # refused until the node's writer has matched us
    while True:
        res = _call(ctl, ctl.step, ctl.step_request(ticks))   # what we sent taken first
        if res.success or not res.message.startswith("not started") or time.monotonic() > end:
            break
        ctl.spin(0.05)
    assert res.success, res.message


def _fault(kind, target="", value=math.nan, at=math.nan, duration=math.nan, seed=0):
    return InjectFault.Request(kind=kind, target=target, value=value, at=at, duration=duration,
                               seed=seed)


def test_faults_injected_from_another_process_act_on_the_plant_and_clear(node_factory):
    proc, ctl = node_factory("/faulty", *CAR)
    inject = ctl.node.create_client(InjectFault, "gearbox_sim/inject_fault")
    clear = ctl.node.create_client(ClearFaults, "gearbox_sim/clear_faults")
    readings = []
    ctl.node.create_subscription(SpeedSensors, "sensors", readings.append, STATE_QOS)
    _step(ctl, 50)
    # refused, each with the field and the value named, and counted
    for bad, words in ((_fault("pressure_melted", "B"), ["inject_fault.kind", "pressure_melted"]),
                       (_fault("pressure_stuck", "F9", 0.0), ["inject_fault.target", "F9"]),
                       (_fault("capacity_loss", "B", 1.5), ["inject_fault.value", "1.5"]),
                       (_fault("commands_lost", "gear_request"), ["gear_request"])):
        res = _call(ctl, inject, bad)
        assert not res.success and all(w in res.message for w in words), res.message
    res = _call(ctl, clear, ClearFaults.Request(kind="melted"))
    assert not res.success and "clear_faults.kind" in res.message
    # accepted: the label back; one starting at 0.1 s on the stamps' time
    res = _call(ctl, inject, _fault("pressure_stuck", "B", 0.0, at=0.1))
    assert res.success and res.message == "pressure_stuck:B=0"
    assert _call(ctl, inject, _fault("sensor_dropout", "output")).success
    assert _call(ctl, inject, _fault("commands_lost", "clutch_pressures")).success
    ctl.command(["D"], [1.0e6])   # lost: D stays empty
    _step(ctl, 350)
    assert ctl.wait_for(lambda: len(ctl.states) >= 400)
    states = ctl.states
    stamps = [s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in states]
    assert all(abs(b - a - 1e-3) < 1e-9 for a, b in zip(stamps, stamps[1:]))   # one tick apart
    b, d = list(states[0].clutch_name).index("B"), list(states[0].clutch_name).index("D")
    early = [s for t, s in zip(stamps, states) if t < 0.1 - 1e-9]
    late = [s for t, s in zip(stamps, states) if t > 0.1 + 1e-9]
    assert all("pressure_stuck:B=0" not in s.active_faults for s in early)
    assert all(list(s.active_faults) == ["pressure_stuck:B=0", "sensor_dropout:output",
                                         "commands_lost:clutch_pressures"] for s in late)
    last = states[-1]
    assert last.clutch_pressure[b] < 1e3 and last.clutch_pressure_command[b] == 1.6e6
    assert not last.clutch_locked[b] and last.gear == last.GEAR_NONE    # 3rd lost with B
    assert last.clutch_pressure_command[d] == 0.0
    assert ctl.wait_for(lambda: readings and readings[-1].header.stamp.nanosec > 3e8)
    assert readings[-1].output_speed == 0.0 and readings[-1].engine_speed > 10.0
    # the diagnostics name them, and count what was refused and lost
    # (a report from after the step: one sent between the injections and it has the stuck
    # pressure, due at 0.1 s, not active yet)
    def after_the_step(d):
        v = _values(d)
        return v.get("faults_injected") == "3" and "pressure_stuck:B=0" in v.get("faults_active", "")
    assert ctl.wait_for(lambda: any(after_the_step(d) for d in ctl.diags), 10.0)
    values = _values(next(d for d in reversed(ctl.diags) if after_the_step(d)))
    assert values["rejected_inject_fault"] == "4" and values["rejected_clear_faults"] == "1"
    assert "pressure_stuck:B=0" in values["faults_active"]
    assert int(values["commands_lost_to_fault_clutch_pressures"]) >= 1
    # cleared: no fault named from the next state on, the healthy plant back
    res = _call(ctl, clear, ClearFaults.Request())
    assert res.success and res.cleared == 3
    n = len(ctl.states)
    ctl.command(["B", "C", "E"], [1.6e6] * 3)
    _step(ctl, 400)
    assert ctl.wait_for(lambda: len(ctl.states) >= n + 400)
    after = ctl.states[n:]
    assert all(not s.active_faults for s in after)
    assert after[-1].clutch_pressure[b] > 1.5e6 and after[-1].gear == 3    # 3rd again
    assert ctl.wait_for(lambda: readings[-1].output_speed > 10.0)
    assert proc.poll() is None


def _values(diag):
    return {kv.key: kv.value for st in diag.status for kv in st.values}


def test_a_fault_request_reads_ros_defaults_as_not_given():
    from pgbox_sim.node.fault_services import fault_spec
    assert fault_spec(InjectFault.Request(kind="no_response", target="E")) == \
        {"kind": "no_response", "target": "E"}
    assert fault_spec(InjectFault.Request(kind="pressure_stuck", target="E")) == \
        {"kind": "pressure_stuck", "target": "E", "value": 0.0}
    assert fault_spec(_fault("commands_delayed", "clutch_pressures, road_grade", 0.05,
                             duration=2.0)) == \
        {"kind": "commands_delayed", "target": ["clutch_pressures", "road_grade"],
         "value": 0.05, "for": 2.0}
    assert fault_spec(_fault("sensor_noise", "output", 1.0, seed=4))["seed"] == 4
    assert "for" not in fault_spec(_fault("sensor_frozen", "output", duration=math.inf))
