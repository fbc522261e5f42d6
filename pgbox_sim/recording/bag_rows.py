"""A bag's messages read from their CDR bytes by one ``struct`` unpack each, without ROS.

Reading a bench case's bag back cost more CPU than the bench's whole drive of the case:
rosbags' deserializer builds a message object with an array per sequence, about 60 us for a
``GearboxState`` on this project's VM (36 000 states of ``part_load_upshifts``: 4.6 s of the
6.1 s ``read_run`` took under cProfile). A stream's states keep their strings and sequence
lengths (the gearbox's names, the active faults' labels) for long runs, so their numbers are
at the same offsets: a :class:`Layout` laid out from one message (by the message definition
the bag itself carries, through rosbags' type store) reads every following one whose
constant bytes (strings, lengths) are those of the message it was made from, in one unpack;
a message with others gets a layout of its own.

Plain little-endian CDR only (``00 01`` in the encapsulation header, what the ROS 2
middlewares write for these types); :meth:`RowReader.read` gives None for anything else and
for bytes that do not hold a whole message, and the caller deserializes those as before.
"""
import operator
import re
import struct

import numpy as np
from numpy.lib.recfunctions import structured_to_unstructured

from ..node.state_wire import ENCAPSULATION

#: struct codes and sizes of the ROS primitive types, by the .msg names the bag's definitions
#: use (state_wire.PRIMITIVES has them by the IDL names rclpy gives)
PRIMITIVES = {"bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "uint8": ("B", 1),
              "int8": ("b", 1), "uint16": ("H", 2), "int16": ("h", 2), "uint32": ("I", 4),
              "int32": ("i", 4), "uint64": ("Q", 8), "int64": ("q", 8), "float32": ("f", 4),
              "float64": ("d", 8)}
BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4   # rosbags' Nodetype values
_LENGTH = struct.Struct("<I")
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


def _numbers_dtype(fmt, size):
    """A numpy record of the numbers of a message unpacked by the struct codes `fmt` (after
    the encapsulation header), `size` bytes with the header: one field per code, its
    repeat count the field's shape, the pad bytes (``x``) skipped."""
    names, formats, offsets, at = [], [], [], len(ENCAPSULATION)
    for count, code in _TOKEN.findall("".join(fmt)):
        n = int(count) if count else 1
        width = struct.calcsize("<" + code)
        if code != "x":
            names.append(f"v{len(names)}")
            formats.append((np.dtype("<" + code), (n,)) if n != 1 else np.dtype("<" + code))
            offsets.append(at)
        at += n * width
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": size})


class NotPlain(ValueError):
    """Bytes this module does not read (another encoding, a message cut short, a type it
    has no layout for)."""


class Layout:
    """Where each number of a message is, for messages with the strings and lengths of the
    one it was laid out from.

    Attributes
    ----------
    struct : struct.Struct
        Unpacks the numbers (and the lengths) from the bytes after the encapsulation header.
    size : int
        Bytes of such a message, the header included.
    index : dict
        Field path (``header.stamp.sec``, ``speed``) -> the position of a number or the
        slice of a sequence's in the unpacked values.
    strings : dict
        Field path -> the string (or tuple of strings) of every message of this layout.
    """

    def __init__(self, fmt, size, constant, lengths, index, strings):
        self.struct = struct.Struct("<" + "".join(fmt))
        self.size = size
        self._constant = [(start, start + len(chunk), chunk) for start, chunk in constant]
        at = [k for k, _ in lengths]   # the lengths, unpacked with the numbers
        self._lengths = operator.itemgetter(*at) if at else None
        self._expected = lengths[0][1] if len(at) == 1 else tuple(n for _, n in lengths)
        self._length_at, self._length_is = at, [n for _, n in lengths]
        self.index, self.strings = index, strings
        self._dtype = _numbers_dtype(fmt, size)

    def matches(self, data):
        """Whether `data` has this layout's size and constant bytes (its lengths are
        checked by :meth:`numbers`)."""
        if len(data) != self.size:
            return False
        for start, end, chunk in self._constant:
            if data[start:end] != chunk:
                return False
        return True

    def numbers(self, datas):
        """The numbers of the messages `datas` (each :meth:`matches`) as one row of floats a
        message, the values :meth:`values` gives, in one read of them all; None where a
        message's sequence lengths are not this layout's."""
        rows = structured_to_unstructured(np.frombuffer(b"".join(datas), dtype=self._dtype),
                                          dtype=float)
        if self._length_at and not np.all(rows[:, self._length_at] == self._length_is):
            return None
        return rows

    def values(self, data):
        """The numbers of the message in `data` (in the message's order, its sequences'
        lengths among them), or None where it is not of this layout."""
        if len(data) != self.size:
            return None
        for start, end, chunk in self._constant:
            if data[start:end] != chunk:
                return None
        values = self.struct.unpack_from(data, len(ENCAPSULATION))
        if self._lengths is not None and self._lengths(values) != self._expected:
            return None
        return values


class _Walk:
    """One message's bytes walked by its definition: the layout it has."""

    def __init__(self, data, fielddefs):
        self.data, self.defs = data, fielddefs
        self.at = len(ENCAPSULATION)
        self.fmt, self.constant, self.index, self.strings = [], [], {}, {}
        self.lengths = []   # (position among the values, length) of each length
        self.n_values = 0

    def _align(self, size):
        pad = -(self.at - len(ENCAPSULATION)) % size
        if pad:
            self.fmt.append(f"{pad}x")
            self.at += pad

    def _keep(self, n):
        """The next `n` bytes are constant for the layout (a length, a string)."""
        start = self.at
        if start + n > len(self.data):
            raise NotPlain("the message ends early")
        self.fmt.append(f"{n}x")
        self.at += n
        if self.constant and self.constant[-1][0] + len(self.constant[-1][1]) == start:
            s, chunk = self.constant[-1]
            self.constant[-1] = (s, chunk + bytes(self.data[start:start + n]))
        else:
            self.constant.append((start, bytes(self.data[start:start + n])))

    def _length(self):
        """A sequence's or a string's length, unpacked with the numbers and checked."""
        self._align(4)
        if self.at + 4 > len(self.data):
            raise NotPlain("the message ends early")
        (n,) = _LENGTH.unpack_from(self.data, self.at)
        self.fmt.append("I")
        self.at += 4
        self.lengths.append((self.n_values, n))
        self.n_values += 1
        return n

    def _string(self):
        n = self._length()
        start = self.at
        self._keep(n)
        return bytes(self.data[start:start + n]).rstrip(b"\0").decode("utf-8", "replace")

    def _numbers(self, path, kind, n):
        code, size = PRIMITIVES[kind]
        if n:
            self._align(size)
        if self.at + n * size > len(self.data):
            raise NotPlain("the message ends early")
        self.fmt.append(f"{n}{code}")
        self.at += n * size
        self.index[path] = slice(self.n_values, self.n_values + n)
        self.n_values += n

    def message(self, msgtype, prefix=""):
        for name, (node, spec) in self.defs[msgtype][1]:
            path = prefix + name
            if node == NAME:
                self.message(spec, path + ".")
            elif node == BASE:
                kind = spec[0]
                if kind == "string":
                    self.strings[path] = self._string()
                elif kind in PRIMITIVES:
                    self._numbers(path, kind, 1)
                    self.index[path] = self.index[path].start   # a scalar: its position
                else:
                    raise NotPlain(f"{path}: type {kind}")
            elif node in (SEQUENCE, ARRAY):
                (inner, inner_spec), count = spec
                n = self._length() if node == SEQUENCE else count
                if inner == BASE and inner_spec[0] == "string":
                    self.strings[path] = tuple(self._string() for _ in range(n))
                elif inner == BASE and inner_spec[0] in PRIMITIVES:
                    self._numbers(path, inner_spec[0], n)
                else:
                    raise NotPlain(f"{path}: sequences of {inner_spec}")
            else:
                raise NotPlain(f"{path}: node type {node}")

    def layout(self, msgtype):
        if bytes(self.data[:4]) != ENCAPSULATION:
            raise NotPlain("not plain little-endian CDR")
        self.message(msgtype)
        end = len(self.data) - self.at
        if 0 < end < 4:   # the serializer's padding of the whole to 4 bytes
            self.fmt.append(f"{end}x")
            self.at += end
        return Layout(self.fmt, self.at, self.constant, self.lengths, self.index, self.strings)


def _field(msg, path):
    for name in path.split("."):
        msg = getattr(msg, name)
    return msg


def _same(ours, theirs):
    """Whether the values a layout unpacked are those of the deserializer's message."""
    if isinstance(ours, tuple):   # a sequence: its numbers, or its strings
        theirs = list(theirs)
        return len(ours) == len(theirs) and all(_same(a, b) for a, b in zip(ours, theirs))
    if isinstance(ours, str):
        return ours == theirs
    return ours == theirs or (ours != ours and theirs != theirs)   # NaN is NaN


class RowReader:
    """Messages of `msgtype` read by their layouts.

    Parameters
    ----------
    fielddefs : mapping
        rosbags' ``typestore.fielddefs`` (the definitions the bag carries).
    msgtype : str
        ``pkg/msg/Name``.
    deserialize : callable
        ``deserialize(data)``: the message as the bag's reader makes it. Each new layout's
        first message is read both ways and the layout kept only where every value agrees
        (a definition this module reads otherwise than the deserializer: not used at all).
    """

    def __init__(self, fielddefs, msgtype, deserialize):
        self.defs, self.msgtype, self._deserialize = fielddefs, msgtype, deserialize
        self.layout = None   # that of the last message read
        self.usable = True   # False once a layout disagreed with the deserializer

    def read(self, data):
        """``(layout, values)`` of the message in `data` (values: the numbers unpacked, in
        the message's order), or None for bytes it does not read."""
        if not self.usable:
            return None
        layout = self.layout
        values = layout.values(data) if layout is not None else None
        if values is None:
            try:
                layout = _Walk(data, self.defs).layout(self.msgtype)
            except (NotPlain, KeyError, struct.error):
                return None
            if len(data) != layout.size:   # bytes after the message: not ours to judge
                return None
            values = layout.struct.unpack_from(data, len(ENCAPSULATION))
            if not self._agrees(layout, values, self._deserialize(data)):
                self.usable = False
                return None
            self.layout = layout
        return layout, values

    def layout_of(self, data):
        """The layout of the message in `data` (as :meth:`read` finds it, without unpacking
        a message of the last one: its lengths are checked by :meth:`Layout.numbers`), or
        None for bytes it does not read."""
        layout = self.layout
        if self.usable and layout is not None and layout.matches(data):
            return layout
        got = self.read(data)
        return None if got is None else got[0]

    @staticmethod
    def _agrees(layout, values, msg):
        for path, at in layout.index.items():
            ours = values[at] if isinstance(at, int) else tuple(values[at])
            if not _same(ours, _field(msg, path)):
                return False
        return all(_same(text, _field(msg, path)) for path, text in layout.strings.items())
