"""``pgbox_msgs/GearboxState`` from the simulator: what ``gearbox_sim`` publishes each tick,
as a message object or (the node's hot path) as its serialized bytes
(:mod:`~pgbox_sim.ros.state_wire`)."""
from pgbox_msgs.msg import GearboxState, SpeedSensors

from .stamps import set_stamp, split
from .state_wire import CdrLayout

# the fields that change from tick to tick; the rest (frame id, names, lengths) are fixed
VARIABLE = ("header.stamp.sec", "header.stamp.nanosec", "speed", "clutch_slip",
            "clutch_torque", "clutch_capacity", "clutch_pressure", "clutch_locked",
            "shaft_torque", "input_torque", "load_torque", "gear", "engine_speed",
            "turbine_speed", "vehicle_speed", "vehicle_acceleration", "engine_torque",
            "clutch_pressure_command", "clutch_fill")
# the float arrays with one entry per clutch
PER_CLUTCH = ("clutch_slip", "clutch_torque", "clutch_capacity", "clutch_pressure",
              "clutch_pressure_command", "clutch_fill")
_NAN = float("nan")
# message field -> the simulator's output written there (PowertrainSimulator.output_writer)
WRITTEN = {"speed": "speeds", "clutch_slip": "slips", "clutch_torque": "torques",
           "clutch_capacity": "capacities", "clutch_pressure": "pressures",
           "clutch_locked": "locked", "shaft_torque": "shaft_torque",
           "input_torque": "input_torque", "load_torque": "load_torque",
           "engine_speed": "engine_speed", "turbine_speed": "turbine_speed",
           "vehicle_speed": "vehicle_speed", "vehicle_acceleration": "acceleration",
           "clutch_pressure_command": "setpoints", "clutch_fill": "fill"}
# message fields that repeat another one: engine_torque is the input torque
REPEATS = {"engine_torque": "input_torque"}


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
        return self._message(self.values(sim, t))

    def serialized(self, sim, t):
        """The same state as its CDR bytes (``Publisher.publish`` takes them as they are):
        the first message of `sim` packed from :meth:`values`, then each one rewritten in
        place by the simulator's ``output_writer`` (for a gearbox alone one compiled call:
        outputs, stamp and gear straight from the compiled step's state)."""
        if sim is not self._sim:
            self._buffer = bytearray(self.layout.pack(self.values(sim, t)))
            self._writer = sim.output_writer(self._offsets, self._copies,
                                             GearboxState.GEAR_NONE)
            self._sim = sim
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

    def sensors(self, sim, t):
        """A ``SpeedSensors`` message when a sensor took a reading in the last step, else None."""
        new = [s for s in sim.sensors.values() if abs(s.t_reading - sim.t) < 1e-12]
        if not new:
            return None
        msg = SpeedSensors()
        set_stamp(msg.header, t)
        msg.engine_speed, msg.turbine_speed, msg.output_speed = (
            sim.sensors[n].reading if n in sim.sensors else _NAN
            for n in ("engine", "turbine", "output"))
        return msg
