"""``pgbox_msgs/GearboxState`` from the simulator: what ``gearbox_sim`` publishes each tick,
as a message object or (the node's hot path) as its serialized bytes
(:mod:`~pgbox_sim.node.state_wire`)."""
import struct

from pgbox_msgs.msg import GearboxState, SpeedSensors

from .stamps import set_stamp, split
from .state_wire import CdrLayout

# the fields that change from tick to tick; the rest (frame id, names, lengths) are fixed
VARIABLE = ("header.stamp.sec", "header.stamp.nanosec", "speed", "clutch_slip",
            "clutch_torque", "clutch_capacity", "clutch_pressure", "clutch_locked",
            "shaft_torque", "input_torque", "load_torque", "gear", "engine_speed",
            "turbine_speed", "vehicle_speed", "vehicle_acceleration", "engine_torque",
            "clutch_pressure_command", "clutch_fill", "atf_temperature", "clutch_temperature",
            "vehicle_jerk", "half_shaft_torque", "wheel_speed", "tyre_slip")
# the float arrays with one entry per clutch
PER_CLUTCH = ("clutch_slip", "clutch_torque", "clutch_capacity", "clutch_pressure",
              "clutch_pressure_command", "clutch_fill", "clutch_temperature")
_NAN = float("nan")
# message field -> the simulator's output written there (PowertrainSimulator.output_writer)
WRITTEN = {"speed": "speeds", "clutch_slip": "slips", "clutch_torque": "torques",
           "clutch_capacity": "capacities", "clutch_pressure": "pressures",
           "clutch_locked": "locked", "shaft_torque": "shaft_torque",
           "input_torque": "input_torque", "load_torque": "load_torque",
           "engine_speed": "engine_speed", "turbine_speed": "turbine_speed",
           "vehicle_speed": "vehicle_speed", "vehicle_acceleration": "acceleration",
           "clutch_pressure_command": "setpoints", "clutch_fill": "fill",
           "atf_temperature": "atf_temperature", "clutch_temperature": "clutch_temperatures",
           "vehicle_jerk": "vehicle_jerk", "half_shaft_torque": "half_shaft_torque",
           "wheel_speed": "wheel_speed", "tyre_slip": "tyre_slip"}
# message fields that repeat another one: engine_torque is the input torque
REPEATS = {"engine_torque": "input_torque"}
#: The most the fault labels of a state take [B]; more faults at once are summed up in the
#: last label (``+3 more``).
FAULT_LABEL_BYTES = 1536


class StateMessages:
    """Fills a ``GearboxState`` from a :class:`~pgbox_sim.model.powertrain_sim.PowertrainSimulator`.

    The names (frame id = the gearbox's name, inertia and clutch names) are made once; the
    arrays follow the gearbox file. :meth:`values` gives one tick's numbers;
    :meth:`fill` builds the message from them, :meth:`serialized` packs its bytes.
    """

    def __init__(self, gearbox):
        self.frame_id = gearbox.name
        self.inertia_name = list(gearbox.inertia_names)
        self.clutch_name = list(gearbox.clutch_names)
        nw, nc = len(self.inertia_name), len(self.clutch_name)
        proto = GearboxState(inertia_name=self.inertia_name, clutch_name=self.clutch_name,
                             speed=[0.0] * nw, clutch_locked=[False] * nc,
                             **{k: [0.0] * nc for k in PER_CLUTCH})
        proto.header.frame_id = self.frame_id
        self.layout = CdrLayout(proto, VARIABLE)
        at = self.layout.offsets
        if at["header.stamp.nanosec"] != at["header.stamp.sec"] + 4:
            raise ValueError("GearboxState: header.stamp.nanosec does not follow sec")
        # message field -> byte offset, as the simulator's output_writer writes them
        self._offsets = {out: at[field] for field, out in WRITTEN.items()}
        self._offsets.update(stamp=at["header.stamp.sec"], gear=at["gear"])
        # fields that repeat another: copied within the message
        self._copies = [(at[field], at[source], 8) for field, source in REPEATS.items()]
        self._buffer = None   # the last message's bytes, rewritten in place each tick
        self._writer = self._sim = None
        # active_faults, the message's last field: the labels in the buffer, and where their
        # sequence starts (the prototype's empty one: its length, 4 bytes, ends the message)
        self._labels = []
        self._faults_at = self.layout.size - 4

    @staticmethod
    def values(sim, t):
        """The variable fields of the state of `sim` at stamp `t` [s] (simulated time plus
        any clock offset), by their paths in the message."""
        sec, nsec = split(t)
        o = sim.outputs()   # pressures: actual (the piston's where hydraulics)
        gear = o["gear"]
        out = {"header.stamp.sec": sec, "header.stamp.nanosec": nsec,
               "gear": GearboxState.GEAR_NONE if gear is None else gear}
        out.update((field, o[name]) for field, name in WRITTEN.items())
        out.update((field, out[source]) for field, source in REPEATS.items())
        return out

    def fill(self, sim, t):
        """The state of `sim` stamped at `t` [s], as a message object."""
        msg = self._message(self.values(sim, t))
        msg.active_faults = sim.faults.labels
        return msg

    def serialized(self, sim, t):
        """The same state as its CDR bytes (``Publisher.publish`` takes them as they are):
        the first message of `sim` packed from :meth:`values`, then each one rewritten in
        place by the simulator's ``output_writer`` (for a gearbox alone one compiled call:
        outputs, stamp and gear straight from the compiled step's state)."""
        if sim is not self._sim:
            self._buffer = bytearray(self.layout.pack(self.values(sim, t)))
            self._writer = sim.output_writer(self._offsets, self._copies,
                                             GearboxState.GEAR_NONE)
            self._sim, self._labels = sim, []
        labels = sim.faults.labels if sim.faults.active else []
        if labels != self._labels:   # the faults in force changed: the message's tail anew
            del self._buffer[self._faults_at:]
            self._buffer += string_sequence(fitting(labels), self._faults_at - 4)
            self._labels = labels
        self._writer(self._buffer, t)
        return bytes(self._buffer)

    def wire_matches(self, sim):
        """Whether :meth:`serialized` gives exactly the bytes rclpy makes of :meth:`fill`."""
        values = self.values(sim, sim.t)
        return self.layout.check(self._message(values), values)

    def _message(self, v):
        msg = GearboxState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = (v["header.stamp.sec"],
                                                          v["header.stamp.nanosec"])
        msg.header.frame_id = self.frame_id
        msg.inertia_name = self.inertia_name
        msg.clutch_name = self.clutch_name
        for name in VARIABLE[2:]:
            setattr(msg, name, v[name])
        return msg

    def wire_matches_faults(self, sim, labels):
        """Whether the bytes of a state with fault `labels` are rclpy's (the tail
        :func:`string_sequence` writes)."""
        from rclpy.serialization import serialize_message
        values = self.values(sim, sim.t)
        msg = self._message(values)
        msg.active_faults = list(labels)
        packed, pads = bytearray(self.layout.pack(values)), []
        del packed[self._faults_at:]
        packed += string_sequence(list(labels), self._faults_at - 4, pads)
        theirs = bytearray(serialize_message(msg))
        # alignment gaps aside: rclpy leaves them uninitialized, they are zero here
        for start, end in self.layout.padding + [(a + self._faults_at, b + self._faults_at)
                                                  for a, b in pads]:
            theirs[start:end] = packed[start:end]
        return theirs == packed

    def sensors(self, sim, t):
        """A ``SpeedSensors`` message when a speed sensor took a reading in the last step, else
        None; the ATF temperature sensor's reading rides along."""
        new = [s for s in sim.sensors.values() if abs(s.t_reading - sim.t) < 1e-12]
        if not new:
            return None
        msg = SpeedSensors()
        set_stamp(msg.header, t)
        msg.engine_speed, msg.turbine_speed, msg.output_speed = (
            sim.sensors[n].reading if n in sim.sensors else _NAN
            for n in ("engine", "turbine", "output"))
        msg.atf_temperature = sim.atf_sensor.reading if sim.atf_sensor is not None else _NAN
        return msg


def string_sequence(strings, at, pads=None):
    """A CDR ``string[]`` starting `at` bytes after the origin of alignment (the end of the
    encapsulation header): its length, then each string's length (with its NUL, aligned to
    4) and its bytes with the NUL. The alignment gaps, as (start, end) within the bytes
    returned, are appended to `pads` when given."""
    out = bytearray(struct.pack("<I", len(strings)))
    pos = at + 4
    for text in strings:
        data = text.encode() + b"\0"
        pad = -pos % 4
        if pad and pads is not None:
            pads.append((len(out), len(out) + pad))
        out += b"\0" * pad + struct.pack("<I", len(data)) + data
        pos += pad + 4 + len(data)
    return bytes(out)


def fitting(labels, room=FAULT_LABEL_BYTES):
    """`labels` as many as fit in `room` bytes of a ``string[]`` (8 bytes each besides the
    text, at most), the rest counted in a last label."""
    out, used = [], 4
    for k, text in enumerate(labels):
        need = len(text.encode()) + 8
        if used + need > room - 24:
            return out + [f"+{len(labels) - k} more"]
        out.append(text)
        used += need
    return out
