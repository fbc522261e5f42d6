"""The state packed as CDR bytes (the node's hot path) against rclpy's own serialization."""
import math

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from pgbox_msgs.msg import GearboxState  # noqa: E402
from pgbox_sim.model import step_kernel  # noqa: E402
from pgbox_sim.model.gearbox_file import bundled_gearboxes  # noqa: E402
from pgbox_sim.model.powertrain import load_powertrain  # noqa: E402
from pgbox_sim.model.powertrain_sim import PowertrainSimulator  # noqa: E402
from pgbox_sim.node.state_message import VARIABLE, StateMessages  # noqa: E402
from pgbox_sim.node.state_wire import CdrLayout, LayoutError  # noqa: E402


def _sim_in_a_shift(name):
    """A simulator stepped into its first upshift: clutches locked and slipping, pressures
    ramping, a stamp with nanoseconds."""
    pt = load_powertrain(name)
    gb = pt.gearbox
    sim = PowertrainSimulator(pt, 1e-3)
    first = min(g for g in gb.gears if g > 0)
    hold = [2e6 if i in gb.gears[first] else 0.0 for i in range(gb.n_clutches)]
    sim.reset(first, 120.0, engine_speed=130.0 if pt.converter else None, setpoints=hold)
    onto = sorted(set(gb.gears[first + 1]) - set(gb.gears[first]))
    for k in range(40):
        sp = list(hold)
        for i in onto:
            sp[i] = 5e4 * k
        sim.step(sp, 300.0 if pt.engine is None else None,
                 100.0 if pt.vehicle is None else None)
    return pt, sim


def _fields(msg):
    return {k: getattr(msg, k) for k in GearboxState.get_fields_and_field_types()}


def _same(a, b):
    if isinstance(a, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if hasattr(a, "__len__") and not isinstance(a, str):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


@pytest.mark.parametrize("name", sorted(bundled_gearboxes()) + ["zf_8hp70_car"])
def test_packed_bytes_are_rclpys_serialization_and_read_back_as_the_message(name):
    pt, sim = _sim_in_a_shift(name)
    messages = StateMessages(pt.gearbox)
    t = sim.t + 12345.000678901
    msg, data = messages.fill(sim, t), messages.serialized(sim, t)
    assert messages.wire_matches(sim)
    theirs = serialize_message(msg)
    assert len(data) == len(theirs) == messages.layout.size
    gaps = {i for a, b in messages.layout.padding for i in range(a, b)}
    assert [x for i, x in enumerate(data) if i not in gaps] == \
        [x for i, x in enumerate(theirs) if i not in gaps]
    back = deserialize_message(data, GearboxState)
    for field, value in _fields(msg).items():
        if field != "header":
            assert _same(getattr(back, field), value), field
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == divmod(round(t * 1e9), 10**9)
    assert back.header.stamp.sec == 12345
    assert back.header.frame_id == pt.gearbox.name


def test_a_changed_value_changes_only_its_own_bytes():
    pt, sim = _sim_in_a_shift("six_speed")
    messages = StateMessages(pt.gearbox)
    values = messages.values(sim, sim.t)
    before = messages.layout.pack(values)
    values["clutch_torque"] = list(values["clutch_torque"])
    values["clutch_torque"][2] = -777.25
    back = deserialize_message(messages.layout.pack(values), GearboxState)
    assert back.clutch_torque[2] == -777.25
    assert list(back.speed) == list(deserialize_message(before, GearboxState).speed)


def test_the_layout_refuses_a_path_that_is_not_a_field():
    with pytest.raises(LayoutError, match="clutch_temperature"):
        CdrLayout(GearboxState(), VARIABLE + ("clutch_temperature",))


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
@pytest.mark.parametrize("name", sorted(bundled_gearboxes()) + ["zf_8hp70_car",
                                                                "zf_8hp70_car_driveline"])
def test_the_state_rewritten_in_place_each_tick_is_the_state_packed_anew(name, compiled,
                                                                          monkeypatch):
    """The hot path writes the simulator's outputs into the last message's bytes (from the
    compiled step's state where that is current, the powertrain's own in one compiled call):
    every tick through a whole upshift, the lock included (a step of the Python path), it
    equals the state packed from scratch; with the kernel off, the writer's Python path does
    the same."""
    if not compiled:
        monkeypatch.setattr(step_kernel, "available", lambda: False)
        monkeypatch.setattr(step_kernel, "doubles_into", None)
    pt, sim = _sim_in_a_shift(name)
    gb = pt.gearbox
    messages = StateMessages(gb)
    first = min(g for g in gb.gears if g > 0)
    hold = [2e6 if i in gb.gears[first] | gb.gears[first + 1] else 0.0
            for i in range(gb.n_clutches)]
    gears, t_offset = set(), 1.5e3 + 1.25e-7
    for k in range(400):
        sp = [p * min(1.0, k / 200.0) if i not in gb.gears[first] else p
              for i, p in enumerate(hold)]
        if k > 300:   # off-going released: the box ends in the next gear
            sp = [p if i in gb.gears[first + 1] else 0.0 for i, p in enumerate(hold)]
        sim.step(sp, 300.0 if pt.engine is None else None,
                 100.0 if pt.vehicle is None else None)
        t = sim.t + t_offset
        assert messages.serialized(sim, t) == messages.layout.pack(messages.values(sim, t)), k
        gears.add(sim.gear)
    assert sim.kernel == compiled   # compiled: the kernel's state was written straight in
    assert first + 1 in gears and (None in gears or first in gears), gears


def test_the_output_writer_refuses_an_unknown_field():
    pt, sim = _sim_in_a_shift("six_speed")
    with pytest.raises(ValueError, match="clutch_temperature"):
        sim.output_writer({"clutch_temperature": 4})
    with pytest.raises(ValueError, match="speeds"):
        sim.output_writer({"turbine_speed": 4})


@pytest.mark.parametrize("labels", [[], ["a"], ["pressure_stuck:E=0", "xy"],
                                    ["commands_lost:clutch_pressures,road_grade"] * 5])
def test_the_fault_labels_at_the_end_of_a_state_are_rclpys_bytes(labels):
    pt = load_powertrain("zf_8hp70_car")
    sim = PowertrainSimulator(pt, 1e-3)
    sim.reset(3, 200.0, output_speed=200.0 / pt.gearbox.ratio(3),
              setpoints=[0.0] * pt.gearbox.n_clutches)
    assert StateMessages(pt.gearbox).wire_matches_faults(sim, labels)


def test_a_state_names_the_faults_in_force_as_they_change():
    from pgbox_sim.model.faults import fault_from_dict
    from pgbox_sim.node.state_message import FAULT_LABEL_BYTES
    pt = load_powertrain("zf_8hp70_car")
    sim = PowertrainSimulator(pt, 1e-3)
    sim.reset(3, 200.0, output_speed=200.0 / pt.gearbox.ratio(3),
              setpoints=[0.0] * pt.gearbox.n_clutches)
    messages = StateMessages(pt.gearbox)
    healthy = deserialize_message(messages.serialized(sim, 0.0), GearboxState)
    assert list(healthy.active_faults) == []
    for k in range(60):   # more than the room for labels: the rest counted
        sim.faults.inject(fault_from_dict({"kind": "sensor_offset", "target": "output",
                                           "value": float(k)}, pt))
    packed = messages.serialized(sim, 0.001)
    msg = deserialize_message(packed, GearboxState)
    assert msg.active_faults[0] == "sensor_offset:output=0" and \
        msg.active_faults[-1].startswith("+") and msg.active_faults[-1].endswith(" more")
    assert len(packed) <= messages.layout.size + FAULT_LABEL_BYTES
    sim.faults.clear()
    assert list(deserialize_message(messages.serialized(sim, 0.002),
                                    GearboxState).active_faults) == []


def _same_message(ours, theirs):
    """Every field of `ours` (an attribute object or a message) is `theirs`' (a message)."""
    for field, kind in type(theirs).get_fields_and_field_types().items():
        a, b = getattr(ours, field), getattr(theirs, field)
        if "/" in kind and "<" not in kind:
            _same_message(a, b)
        else:
            assert _same(a, b), (field, a, b)


def test_the_fixed_layout_reader_reads_what_rclpy_does_and_lays_out_anew_on_a_change():
    """A stream of states in a shift read by one unpack each (after the first), field for
    field what rclpy reads; a state naming faults (other strings) read by rclpy and laid out
    anew, and the healthy stream after it read fast again."""
    from types import SimpleNamespace

    from pgbox_sim.model.faults import fault_from_dict
    from pgbox_sim.node.state_wire import FixedLayoutReader
    pt, sim = _sim_in_a_shift("zf_8hp70_car")
    messages, reader = StateMessages(pt.gearbox), FixedLayoutReader(GearboxState)
    kinds = []
    for k in range(30):
        data = messages.serialized(sim, sim.t + 0.000123 * k)
        got = reader.read(data)
        _same_message(got, deserialize_message(data, GearboxState))
        kinds.append(type(got))
        sim.step([2e6] * pt.gearbox.n_clutches, None, None)
        if k == 10:
            sim.faults.inject(fault_from_dict({"kind": "sensor_offset", "target": "output",
                                               "value": 3.0}, pt))
        if k == 20:
            sim.faults.clear()
    assert kinds[0] is GearboxState and kinds[11] is GearboxState and kinds[21] is GearboxState
    fast = [k for k, kind in enumerate(kinds) if kind is SimpleNamespace]
    assert fast == [k for k in range(30) if k not in (0, 11, 21)]
    # bytes shorter than the layout go to rclpy, which refuses them
    data = messages.serialized(sim, 1.0)
    assert type(reader.read(data)) is SimpleNamespace
    with pytest.raises(Exception, match="(?i)deserializ"):
        reader.read(data[:40])


def test_the_controllers_pressure_replies_are_rclpys_bytes():
    """The example node's clutch_pressures, packed: deserialized by rclpy they are the
    message with its element names, the answered state's stamp and the pressures."""
    from pgbox_msgs.msg import ClutchPressures
    from pgbox_sim.controller_node.shift_controller_node import PressureMessages
    names = ["A", "B", "C", "D", "E"]
    replies = PressureMessages(names)
    data = replies.message(1234, 567890123, [0.0, 1.6e6, 2.5e5, -0.0, 3.125])
    assert isinstance(data, bytes)
    msg = deserialize_message(data, ClutchPressures)
    assert list(msg.name) == names and list(msg.pressure) == [0.0, 1.6e6, 2.5e5, -0.0, 3.125]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1234, 567890123)
    empty = deserialize_message(PressureMessages([]).message(1, 2, []), ClutchPressures)
    assert list(empty.name) == [] and list(empty.pressure) == []
