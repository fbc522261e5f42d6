"""rosbag2 files of gearbox runs, with the rosbags library (no ROS needed to read them).

:func:`read_run` turns a bag into the same columns as the run CSV plus pressures, the recorded
shift requests and the live shift-quality reports (the types: :mod:`~pgbox_sim.recording.bag_types`).
The states are read by their layouts (:mod:`~pgbox_sim.recording.bag_rows`: one unpack a state, the
bag's own message definitions), any state those do not read by rosbags' deserializer.
"""
from pathlib import Path

import numpy as np

from ..model.run_csv import run_columns
from .bag_repair import unfinished
from .bag_rows import RowReader
from .bag_types import MSG_PACKAGE, typestore
from ..node.stamps import seconds

GEAR_NONE = -128   # GearboxState.GEAR_NONE
#: Columns of a bag's stream beyond the run CSV's and the per-clutch pressures, command, fill.
STATE_EXTRAS = ("engine_speed", "turbine_speed", "vehicle_speed", "vehicle_acceleration",
                "engine_torque", "gear")
#: The driveline's columns (GearboxState's fields of the same names), after the temperatures.
FEEL = ("vehicle_jerk", "half_shaft_torque", "wheel_speed", "tyre_slip")


def quality_from_msg(msg):
    """A :class:`~pgbox_sim.control.shift_quality.ShiftQuality` from a pgbox_msgs/ShiftQuality message
    (of rclpy or of rosbags)."""
    from ..control.shift_quality import FEEL_METRICS, ShiftQuality
    # (a bag recorded before the shift-feel metrics has none: NaN)
    return ShiftQuality(None if msg.from_gear == GEAR_NONE else int(msg.from_gear),
                        int(msg.to_gear), float(msg.request_time),
                        float(msg.shift_time) if msg.completed else float("nan"),
                        dict(zip(msg.clutch_name, (float(e) for e in msg.clutch_energy))),
                        float(msg.output_torque_dev_peak), float(msg.output_torque_dev_rms),
                        float(msg.output_jerk_peak), float(msg.input_speed_flare),
                        **{name: float(getattr(msg, name, float("nan")))
                           for name in FEEL_METRICS})


def _state_row(msg, names):
    """A state's row of the stream (a deserialized message; the columns of :func:`read_run`)."""
    command = msg.clutch_pressure_command if len(msg.clutch_pressure_command) \
        else msg.clutch_pressure
    fill = msg.clutch_fill if len(msg.clutch_fill) else np.ones(len(names))
    # (a bag recorded before states had temperatures has none: NaN)
    plates = getattr(msg, "clutch_temperature", ())
    plates = plates if len(plates) else np.full(len(names), np.nan)
    return np.concatenate([[seconds(msg.header)], msg.speed, msg.clutch_slip,
                           msg.clutch_torque, msg.clutch_locked.astype(float),
                           [msg.shaft_torque, msg.input_torque, msg.load_torque],
                           msg.clutch_pressure, command, fill,
                           [msg.engine_speed, msg.turbine_speed,
                            msg.vehicle_speed, msg.vehicle_acceleration,
                            msg.engine_torque,
                            np.nan if msg.gear == GEAR_NONE else msg.gear,
                            getattr(msg, "atf_temperature", np.nan)],
                           plates,
                           # (none in a bag recorded before the driveline)
                           [getattr(msg, name, np.nan) for name in FEEL]])


class _RowPlan:
    """The stream's columns from the values a :class:`~pgbox_sim.recording.bag_rows.Layout`
    unpacks: as :func:`_state_row` makes them from a message, for a block of states at once."""

    def __init__(self, layout):
        self.layout = layout
        ix, text = layout.index, layout.strings
        self.names = list(text["clutch_name"])
        self.frame_id = text["header.frame_id"]
        self.faults = list(text.get("active_faults", ()))
        self.n_w = ix["speed"].stop - ix["speed"].start
        n = len(self.names)

        def span(name, default=()):   # a sequence's positions; empty: `default`'s
            at = ix.get(name)
            return list(range(at.start, at.stop)) if at is not None and at.stop > at.start \
                else list(default)
        nan, one = -2, -1   # stand-ins for the constant columns (see rows())
        command = span("clutch_pressure_command", span("clutch_pressure"))
        self._sec, self._nsec = ix["header.stamp.sec"], ix["header.stamp.nanosec"]
        cols = (span("speed") + span("clutch_slip") + span("clutch_torque")
                + span("clutch_locked") + [ix["shaft_torque"], ix["input_torque"],
                                           ix["load_torque"]]
                + span("clutch_pressure") + command + span("clutch_fill", [one] * n)
                + [ix["engine_speed"], ix["turbine_speed"], ix["vehicle_speed"],
                   ix["vehicle_acceleration"], ix["engine_torque"], ix["gear"],
                   ix.get("atf_temperature", nan)]
                + span("clutch_temperature", [nan] * n) + [ix.get(f, nan) for f in FEEL])
        self._gear_col = 1 + cols.index(ix["gear"])
        self._cols = np.array(cols)

    def t_of(self, values):
        """[s] of one state's values (as :func:`~pgbox_sim.node.stamps.seconds`)."""
        return values[self._sec] + values[self._nsec] * 1e-9

    def rows(self, block):
        """The rows of the states whose bytes are `block` (each of the plan's layout), or
        None where one's sequence lengths are not the layout's."""
        v = self.layout.numbers(block)
        if v is None:
            return None
        v = np.concatenate([v, np.full((len(v), 1), np.nan), np.ones((len(v), 1))], axis=1)
        out = np.empty((len(v), 1 + len(self._cols)))
        out[:, 0] = v[:, self._sec] + v[:, self._nsec] * 1e-9
        out[:, 1:] = v[:, self._cols]   # -2: the NaN column, -1: the ones
        gear = out[:, self._gear_col]
        gear[gear == GEAR_NONE] = np.nan
        return out


def read_run(path, namespace=None, layouts=True):
    """Read a bag of a gearbox run.

    Parameters
    ----------
    path : str or Path
        rosbag2 directory.
    namespace : str, optional
        Namespace of the gearbox topics (default: that of the first GearboxState topic).
    layouts : bool
        Read the states by their layouts (the default); False: each one deserialized by
        rosbags (the same result, slower: ``python -m benchmarks.bags.bench_read_run``).

    Returns
    -------
    dict
        ``stream``: columns as the run CSV (time from the state stamps) plus ``pressure_<clutch>``;
        ``requests``: ``[(request_time, from_gear, to_gear)]`` of accepted shift requests;
        ``quality``: the recorded ShiftQuality messages; ``states``: number of states;
        ``topic``: the state topic read; ``gearbox``: the gearbox's name (the states' frame id);
        ``faults``: ``[(t, labels)]`` at each change of the faults the states name.
    """
    from rosbags.highlevel import AnyReader
    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        if unfinished(path):
            raise ValueError(f"{path}: an unfinished bag (no metadata.yaml: the recorder was "
                             f"killed?); make it whole with: pgbox-sim bag-repair {path}")
        raise ValueError(f"{path}: not a rosbag2 directory (no metadata.yaml)")
    state_type = f"{MSG_PACKAGE}/msg/GearboxState"
    with AnyReader([path], default_typestore=typestore()) as reader:
        state_topics = [c.topic for c in reader.connections
                        if c.msgtype == state_type]
        if namespace is not None:
            want = namespace.rstrip("/") + "/state"
            state_topics = [t for t in state_topics if t == want]
        if not state_topics:
            raise ValueError(f"{path}: no {state_type} topic"
                             + (f" under namespace {namespace!r}" if namespace else ""))
        topic = state_topics[0]
        ns = topic[: -len("state")]
        conns = [c for c in reader.connections if c.topic in
                 (topic, ns + "shift_status", ns + "shift_quality")]
        rows, names, requests, quality, faults = [], None, [], [], []
        fast = RowReader(reader.typestore.fielddefs, state_type,
                         lambda raw: reader.deserialize(raw, state_type)) if layouts else None
        block, plan = [], None   # the states' bytes of one layout since it came, its plan
        box = n_w = None

        def by_message(raw):   # a state deserialized: its row, and its faults where new
            nonlocal names, n_w, box
            msg = reader.deserialize(raw, state_type)
            if names is None:
                names, n_w, box = list(msg.clutch_name), len(msg.speed), msg.header.frame_id
            rows.append(_state_row(msg, names)[None, :])
            # (a bag recorded before states named their faults has none)
            labels = list(getattr(msg, "active_faults", ()))
            if labels != (faults[-1][1] if faults else []):
                faults.append((rows[-1][0, 0], labels))

        def flush():   # the block's rows; by message where a length was not the layout's
            got = plan.rows(block) if block else None
            if got is not None:
                rows.append(got)
            else:
                for raw in block:
                    by_message(raw)
        for conn, _, raw in reader.messages(connections=conns):
            if conn.topic == topic:
                layout = fast.layout_of(raw) if fast is not None else None
                if layout is not None and (plan is None or plan.layout is not layout):
                    first = layout.values(raw)   # a new block's first: its time, its faults
                    if first is None:
                        layout = None
                    else:
                        flush()
                        block, plan = [], _RowPlan(layout)
                        if names is None:
                            names, n_w, box = plan.names, plan.n_w, plan.frame_id
                        if plan.faults != (faults[-1][1] if faults else []):
                            faults.append((plan.t_of(first), plan.faults))
                if layout is not None:
                    block.append(raw)
                    continue
                flush()
                block, plan = [], None
                by_message(raw)
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic.endswith("shift_status"):
                if msg.event == "accepted":
                    requests.append((float(msg.request_time),
                                     None if msg.from_gear == GEAR_NONE else int(msg.from_gear),
                                     int(msg.to_gear)))
            else:
                quality.append(msg)
        flush()
    if not rows:
        raise ValueError(f"{path}: {topic} holds no messages")
    data = np.concatenate(rows)
    states = len(data)
    cols = (run_columns(n_w, names) + [f"pressure_{c}" for c in names]
            + [f"pressure_command_{c}" for c in names] + [f"fill_{c}" for c in names]
            + list(STATE_EXTRAS) + ["atf_temperature"] + [f"temperature_{c}" for c in names]
            + list(FEEL))
    stream = {c: data[:, k] for k, c in enumerate(cols)}
    return dict(stream=stream, requests=requests, quality=quality, states=states, topic=topic,
                gearbox=box, faults=faults)
