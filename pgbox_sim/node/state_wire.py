"""A ROS message serialized without building it: its CDR bytes packed by one precompiled
``struct.Struct`` from the numbers of the tick, published with ``Publisher.publish(bytes)``.

Every sequence of a ``GearboxState`` has a length fixed by the gearbox file and every string
(frame id, inertia and clutch names) is fixed too, so the whole serialized message has one
layout: the constants (lengths, names, alignment padding) are laid out once, the numbers are
packed each tick. That saves building a Python message (about 30 us with its per-field checks
and array conversions) and rclpy's conversion of it to C (about 8 us) on each tick.

The layout is plain CDR, little endian, as the ROS 2 middlewares put it on the wire (an
encapsulation header ``00 01 00 00``, then each primitive aligned to its size, counted from
after that header). :meth:`CdrLayout.check` compares the packed bytes with
``rclpy.serialization.serialize_message`` of the same message; the node falls back to
publishing message objects when they differ (another middleware's encoding).
"""
import struct

ENCAPSULATION = b"\x00\x01\x00\x00"   # CDR little endian, no options
# a ROS primitive type: its struct code and size [bytes] in CDR
PRIMITIVES = {"double": ("d", 8), "float": ("f", 4), "int8": ("b", 1), "uint8": ("B", 1),
              "boolean": ("?", 1), "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4),
              "uint32": ("I", 4), "int64": ("q", 8), "uint64": ("Q", 8), "octet": ("B", 1),
              "char": ("B", 1), "byte": ("B", 1)}


class LayoutError(ValueError):
    """A message field whose serialized size is not fixed by the prototype."""


class CdrLayout:
    """The serialized layout of messages shaped like `prototype` (same strings, same sequence
    lengths), as one ``struct.Struct`` and a packing function compiled for it.

    Parameters
    ----------
    prototype : ROS message
        Strings and sequence lengths as every message will have them; its strings are the
        constants of the layout.
    variable : iterable of str, optional
        Dotted paths of the fields given on each `pack` (``header.stamp.sec``, ``speed``);
        every other field is packed as the prototype has it. None: every number and every
        non-empty sequence of numbers (what :meth:`reader` reads back).

    Attributes
    ----------
    pack : callable
        ``pack(values) -> bytes``: the serialized message (for ``Publisher.publish``) with
        `values`, a dict of each variable field's value (a number, or a sequence of the
        prototype's length).
    padding : list of (int, int)
        Byte ranges of the alignment gaps (zero here).
    offsets : dict
        Byte offset in the whole message (its encapsulation header included) of each variable
        field's first value, by path.
    """

    def __init__(self, prototype, variable=None):
        self._every_number = variable is None
        self._variable = frozenset(variable or ())
        self._fmt, self._plan, self._offset = ["<"], [], 0
        self.padding = []   # (start, end) of each alignment gap, in the whole message's bytes
        self._const, self._scalars = [], set()
        self.offsets = {}
        self._walk(prototype, "")
        self._flush()
        self.struct = struct.Struct("".join(self._fmt))
        self.size = len(ENCAPSULATION) + self.struct.size
        self._prototype = prototype   # its strings and nesting, for reader()
        missing = self._variable - {p for kind, p, _ in self._plan if kind == "field"}
        if missing:
            raise LayoutError(f"not fields of {type(prototype).__name__}: {sorted(missing)}")
        self.pack = self._compile(self._scalars)

    # ---- building -------------------------------------------------------------------------
    def _align(self, size):
        pad = -self._offset % size
        if pad:
            self._fmt.append(f"{pad}x")
            start = len(ENCAPSULATION) + self._offset
            self.padding.append((start, start + pad))
            self._offset += pad

    def _put(self, code, size, value):
        self._align(size)
        self._fmt.append(code)
        self._offset += size
        self._const.append(value)

    def _mark(self, path):
        self.offsets[path] = len(ENCAPSULATION) + self._offset

    def _flush(self):
        if self._const:
            self._plan.append(("const", tuple(self._const), len(self._const)))
            self._const = []

    def _string(self, text):
        data = text.encode() + b"\x00"
        self._put("I", 4, len(data))
        self._fmt.append(f"{len(data)}s")
        self._offset += len(data)
        self._const.append(data)

    def _varies(self, path):
        """Whether the number or numbers at `path` are packed from each `pack`'s values."""
        return self._every_number or path in self._variable

    def _walk(self, msg, prefix):
        for name, kind in type(msg).get_fields_and_field_types().items():
            path, value = prefix + name, getattr(msg, name)
            if kind in PRIMITIVES:
                code, size = PRIMITIVES[kind]
                if self._varies(path):
                    self._align(size)
                    self._flush()
                    self._mark(path)
                    self._fmt.append(code)
                    self._offset += size
                    self._plan.append(("field", path, 1))
                    self._scalars.add(path)
                else:
                    self._put(code, size, value)
            elif kind == "string":
                self._string(value)
            elif kind.startswith("sequence<") and kind.endswith(">"):
                inner = kind[len("sequence<"):-1]
                self._put("I", 4, len(value))
                if inner == "string":
                    for text in value:
                        self._string(text)
                elif inner in PRIMITIVES:
                    code, size = PRIMITIVES[inner]
                    if not len(value):
                        continue
                    self._align(size)
                    if self._varies(path):
                        self._flush()
                        self._mark(path)
                        self._fmt.append(f"{len(value)}{code}")
                        self._plan.append(("field", path, len(value)))
                    else:
                        self._fmt.append(f"{len(value)}{code}")
                        self._const.extend(value)
                    self._offset += size * len(value)
                else:
                    raise LayoutError(f"{path}: sequences of {inner} are not laid out")
            elif "/" in kind and "<" not in kind:
                self._walk(value, path + ".")
            else:
                raise LayoutError(f"{path}: a field of type {kind} has no fixed layout")

    # ---- packing --------------------------------------------------------------------------
    def _compile(self, scalars):
        """``pack(values)`` as one expression: the constants spread from tuples, the values
        looked up by path (a loop over the plan costs twice as much per tick)."""
        env, args = {"_struct": self.struct, "_head": ENCAPSULATION}, []
        for j, (kind, item, n) in enumerate(self._plan):
            if kind == "const":
                env[f"_c{j}"] = item
                args.append(f"*_c{j}")
            else:
                args.append(f"values[{item!r}]" if item in scalars else f"*values[{item!r}]")
        return eval(f"lambda values: _head + _struct.pack({', '.join(args)})", env)  # noqa: S307

    def check(self, message, values):
        """Whether `pack` of `values` gives the bytes rclpy serializes `message` (the
        same message built as an object) to, alignment gaps aside (rclpy leaves them
        uninitialized; they are zero here); the middleware's encoding decides."""
        from rclpy.serialization import serialize_message
        theirs, ours = bytearray(serialize_message(message)), bytearray(self.pack(values))
        for start, end in self.padding:
            theirs[start:end] = ours[start:end]
        return theirs == ours



    def reader(self):
        """``(matches, build)`` compiled for unpacked values (``struct.unpack_from`` of a
        message's bytes after the encapsulation header): `matches(values)` whether they hold
        the prototype's constants (strings, lengths), `build(values)` the message as an
        attribute object (nested ones for nested messages, lists for the packed sequences,
        the prototype's strings and empty sequences as they are)."""
        from types import SimpleNamespace
        checks, where, i = [], {}, 0
        env = {"_NS": SimpleNamespace}
        for j, (kind, item, n) in enumerate(self._plan):
            if kind == "const":
                env[f"_c{j}"] = item
                checks.append(f"v[{i}:{i + n}] == _c{j}")
            else:
                where[item] = f"v[{i}]" if item in self._scalars else f"list(v[{i}:{i + n}])"
            i += n

        def expression(msg, prefix):
            parts = []
            for name, kind in type(msg).get_fields_and_field_types().items():
                path, value = prefix + name, getattr(msg, name)
                if path in where:
                    parts.append(f"{name}={where[path]}")
                elif "/" in kind and "<" not in kind:
                    parts.append(f"{name}={expression(value, path + '.')}")
                else:   # a string, strings, an empty sequence: the prototype's (checked)
                    key = f"_k{len(env)}"
                    env[key] = tuple(value) if not isinstance(value, str) else value
                    parts.append(f"{name}={key}")
            return f"_NS({', '.join(parts)})"
        build = eval(f"lambda v: {expression(self._prototype, '')}", env)  # noqa: S307
        matches = eval(f"lambda v: {' and '.join(checks) or 'True'}", env)  # noqa: S307
        return matches, build


class FixedLayoutReader:
    """Messages of `msg_type` read from their CDR bytes by one ``struct`` unpack, for a stream
    whose strings and sequence lengths stay those of its first message (gearbox_sim's states:
    fixed by the gearbox file).

    rclpy's conversion of a ``GearboxState`` to a Python message costs about 44 us on this
    project's VM, more than the example controller's work on it; the unpack and the attribute
    objects built from it a fraction of that (docs/measured.md). The first message (and any
    whose strings or lengths differ from the layout's, or that is not plain little-endian
    CDR) is converted by rclpy, and the layout is laid out anew from it.

    The messages read are attribute objects with the message's field names (nested ones for
    nested messages, lists for numeric sequences, tuples for string sequences), or rclpy
    messages where converted; read their fields, do not write them.
    """

    def __init__(self, msg_type):
        self.msg_type = msg_type
        self._layout = None   # (layout, matches(values), build(values)), or None

    def read(self, data):
        """The message in `data` (the bytes of a raw take)."""
        msg = self.unpacked(data)
        if msg is not None:
            return msg
        from rclpy.serialization import deserialize_message
        msg = deserialize_message(data, self.msg_type)
        self.lay_out(msg)
        return msg

    def unpacked(self, data):
        """The message in `data` read by the layout, or None where it has other strings or
        lengths (or there is no layout yet)."""
        if self._layout is not None:
            layout, matches, build = self._layout
            if len(data) == layout.size and data[:4] == ENCAPSULATION:
                values = layout.struct.unpack_from(data, len(ENCAPSULATION))
                if matches(values):
                    return build(values)
        return None

    def lay_out(self, msg):
        """Read the next messages by the layout of `msg` (an rclpy message); none for None
        or where a field has no fixed layout (rclpy converts every message then)."""
        if msg is None:
            self._layout = None
            return
        try:
            layout = CdrLayout(msg)
            self._layout = (layout, *layout.reader())
        except LayoutError:
            self._layout = None

