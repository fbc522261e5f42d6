"""Commands read from their CDR bytes (the node's raw takes) against rclpy's own serialization."""
import math

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.serialization import serialize_message  # noqa: E402

from pgbox_msgs.msg import ClutchPressures, DriverInput, RoadGrade, TorqueCommand  # noqa: E402
from pgbox_sim.node.command_wire import CdrReader  # noqa: E402
from pgbox_sim.node.commands import CommandError  # noqa: E402

MESSAGES = [
    ClutchPressures(name=["F1", "F6"], pressure=[1.5e6, 0.0]),
    ClutchPressures(name=[], pressure=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
    ClutchPressures(name=["F\u00e9", "", "LONG_CLUTCH_NAME_7"], pressure=[math.nan, -1.0, math.inf]),
    ClutchPressures(),
    TorqueCommand(torque=-345.25),
    TorqueCommand(torque=math.nan),
    DriverInput(pedal=0.3, brake=1.0),
    RoadGrade(grade=-0.08),
]


def _same(a, b):
    if isinstance(a, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_field_reads_back_as_rclpy_serialized_it(msg):
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 987_654_321
    msg.header.frame_id = "tcu"
    back = CdrReader(type(msg)).read(serialize_message(msg))
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1_700_000_123, 987_654_321)
    assert back.header.frame_id == "tcu"
    for field in type(msg).get_fields_and_field_types():
        if field == "header":
            continue
        ours, theirs = getattr(back, field), getattr(msg, field)
        if isinstance(theirs, float):
            assert _same(ours, theirs), field
        else:
            assert len(ours) == len(theirs) and all(map(_same, ours, theirs)), field


def test_bytes_cut_short_are_malformed_naming_the_field():
    data = serialize_message(ClutchPressures(name=["F1", "F2"], pressure=[1.0, 2.0]))
    reader = CdrReader(ClutchPressures)
    fields = set()
    for end in range(4, len(data) - 1):
        with pytest.raises(CommandError) as err:
            reader.read(data[:end])
        assert err.value.kind == "malformed"
        fields.add(str(err.value).split(":")[0])
    assert {"ClutchPressures.header.stamp.sec", "ClutchPressures.name[1]",
            "ClutchPressures.pressure"} <= fields


def test_a_huge_sequence_length_is_malformed_not_allocated():
    data = bytearray(serialize_message(ClutchPressures(name=[], pressure=[1.0])))
    at = len(data) - 8 - 4   # the pressure sequence's length, before its one value
    data[at:at + 4] = (2**31).to_bytes(4, "little")
    with pytest.raises(CommandError, match="ClutchPressures.pressure: 2147483648 values"):
        CdrReader(ClutchPressures).read(bytes(data))


def test_another_encoding_is_left_to_rclpy():
    data = b"\x00\x00" + serialize_message(TorqueCommand(torque=1.0))[2:]   # big endian
    assert CdrReader(TorqueCommand).read(data) is None


def test_a_stream_read_by_its_layout_keeps_each_messages_own_strings_and_values():
    """The layout of the first message reads the next ones with its strings and lengths;
    any other message (other names of the same size, other lengths, cut short) is read
    field by field, the same values as rclpy's, and a stream that has changed for good is
    laid out anew."""
    from pgbox_sim.node.command_wire import RELAYOUT_AFTER
    reader = CdrReader(ClutchPressures)
    a = ClutchPressures(name=["F1", "F6"], pressure=[1.5e6, 0.0])
    b = ClutchPressures(name=["F2", "F7"], pressure=[2.5e6, 1.0])   # the same size
    c = ClutchPressures(name=["F1"], pressure=[3.0e5])
    stream = [a, a, b, a, c, b] + [b] * (RELAYOUT_AFTER + 3) + [a, b]
    for k, msg in enumerate(stream):
        msg.header.stamp.sec = k
        back = reader.read(serialize_message(msg))
        assert back.header.stamp.sec == k
        assert list(back.name) == list(msg.name) and list(back.pressure) == list(msg.pressure)
    with pytest.raises(CommandError):
        reader.read(serialize_message(b)[:-3])
