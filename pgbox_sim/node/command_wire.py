"""Command messages read from their serialized bytes (a raw take), without building the ROS
message: a take with rclpy's conversion to a Python message cost 24 us on this VM after a
sleep, the raw take 9 us, and reading the few fields of a command here a few more
(docs/measured.md).

A :class:`CdrReader` is compiled once per message type from its fields (primitives, strings,
sequences of either, nested messages such as ``std_msgs/Header``) and reads plain CDR, little
endian (``00 01`` in the encapsulation header: what the ROS 2 middlewares send for these
types). Bytes in another encoding give None, and the caller falls back to
``rclpy.serialization.deserialize_message``. Bytes that do not hold a whole message raise
:class:`~pgbox_sim.node.commands.CommandError` (kind ``malformed``) naming the field.
"""
import struct
from types import SimpleNamespace

from .commands import CommandError
from .state_wire import ENCAPSULATION, PRIMITIVES, FixedLayoutReader

CDR_LE = ENCAPSULATION[:2]   # the representation id: plain CDR, little endian
_HEADER = len(ENCAPSULATION)  # alignment counts from after the encapsulation header
_LENGTH = struct.Struct("<I")
RELAYOUT_AFTER = 64   # messages that miss the layout before one lays it out anew


class CdrReader:
    """Reads messages of `msg_type` from their CDR bytes into attribute objects with the
    message's field names (``msg.header.stamp.sec``, ``msg.pressure``: lists for sequences).

    Parameters
    ----------
    msg_type : type
        A generated ROS message class.
    """

    def __init__(self, msg_type):
        self.msg_type = msg_type
        self._plan = _plan(msg_type)
        self._fixed = FixedLayoutReader(msg_type)   # by the layout of a message read
        self._misses = RELAYOUT_AFTER   # read since the layout, not matching it (none yet)

    def read(self, data):
        """The message in `data` (bytes of a raw take), or None when they are not plain
        little-endian CDR.

        A stream's commands keep their strings and lengths (a controller sends the same
        clutch names each time): a message with those of a message read before is read by
        one ``struct`` unpack (:class:`~pgbox_sim.node.state_wire.FixedLayoutReader`; 24 ->
        4 us a ``ClutchPressures`` of seven elements on this project's VM), any other one
        field by field, and the layout is taken anew from a message after
        :data:`RELAYOUT_AFTER` that did not match it.

        Raises
        ------
        CommandError
            ``malformed``: the bytes end before the message does.
        """
        msg = self._fixed.unpacked(data)
        if msg is not None:
            return msg
        if data[:2] != CDR_LE:
            return None
        msg = _read(self._plan, data, _HEADER, self.msg_type.__name__)[0]
        if self._misses >= RELAYOUT_AFTER:
            self._misses = 0
            from rclpy.serialization import deserialize_message
            try:   # the bytes read well-formed here; rclpy may still refuse them (not UTF-8)
                self._fixed.lay_out(deserialize_message(data, self.msg_type))
            except (RuntimeError, ValueError):
                self._fixed.lay_out(None)
        else:
            self._misses += 1
        return msg


def _plan(msg_type):
    steps = []
    for name, kind in msg_type.get_fields_and_field_types().items():
        if kind in PRIMITIVES:
            code, size = PRIMITIVES[kind]
            steps.append(("value", name, struct.Struct("<" + code), size))
        elif kind == "string":
            steps.append(("string", name, None, 4))
        elif kind.startswith("sequence<") and kind.endswith(">"):
            inner = kind[len("sequence<"):-1]
            if inner == "string":
                steps.append(("strings", name, None, 4))
            elif inner in PRIMITIVES:
                code, size = PRIMITIVES[inner]
                steps.append(("values", name, code, size))
            else:
                raise TypeError(f"{msg_type.__name__}.{name}: sequences of {inner} are not read")
        elif "/" in kind and "<" not in kind and "[" not in kind:
            steps.append(("message", name, _plan(type(getattr(msg_type(), name))), 0))
        else:
            raise TypeError(f"{msg_type.__name__}.{name}: a field of type {kind} is not read")
    return steps


def _aligned(at, size):
    return at + (-(at - _HEADER) % size)


def _string(data, at, where):
    at = _aligned(at, 4)
    if at + 4 > len(data):
        raise CommandError("malformed", f"{where}: the message ends before the string's length")
    (n,) = _LENGTH.unpack_from(data, at)
    at += 4
    if at + n > len(data):
        raise CommandError("malformed", f"{where}: a string of {n} bytes in a message of "
                                        f"{len(data)}")
    try:
        return data[at:at + max(n - 1, 0)].decode(), at + n
    except UnicodeDecodeError:
        raise CommandError("malformed", f"{where}: the string is not UTF-8") from None


def _read(plan, data, at, where):
    out = SimpleNamespace()
    end = len(data)
    for kind, name, fmt, size in plan:
        path = f"{where}.{name}"
        if kind == "value":
            at = _aligned(at, size)
            if at + size > end:
                raise CommandError("malformed", f"{path}: the message ends before it")
            value = fmt.unpack_from(data, at)[0]
            at += size
        elif kind == "string":
            value, at = _string(data, at, path)
        elif kind == "message":
            value, at = _read(fmt, data, at, path)
        else:
            at = _aligned(at, 4)
            if at + 4 > end:
                raise CommandError("malformed", f"{path}: the message ends before its length")
            (n,) = _LENGTH.unpack_from(data, at)
            at += 4
            if kind == "strings":
                value = []
                for i in range(n):
                    text, at = _string(data, at, f"{path}[{i}]")
                    value.append(text)
            else:
                if n:
                    at = _aligned(at, size)
                if at + n * size > end:
                    raise CommandError("malformed", f"{path}: {n} values in a message of "
                                                    f"{end} bytes")
                value = list(struct.unpack_from(f"<{n}{fmt}", data, at))
                at += n * size
        setattr(out, name, value)
    return out, at
