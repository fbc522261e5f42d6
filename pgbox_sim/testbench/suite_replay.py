"""A recorded drive as a test case (``replay: BAG``): the driver's inputs of a rosbag2 recorded
by ``pgbox-record`` (or by the bench) as the case's steps.

Each ``driver_input`` (pedal and brake), ``road_grade`` and ``gear_request`` message becomes a
step at the simulated time it came: the stamp of the newest state recorded before it (its
receive time in the bag), so that a drive found on a rig reaches the next controller version at
the same points of the run. A step's ``wait`` is the time since the one before (the steps'
clock); a pedal and a brake of one message are two steps at the same time, and a message that
changes nothing gives none.
"""
from pathlib import Path

from ..model.validate import ConfigError

#: topics (by their name's last part) -> what they give
DRIVER_TOPICS = ("driver_input", "road_grade", "gear_request")


def replay_steps(path, where="replay"):
    """``(steps, end)``: the bag's driver inputs as step mappings (the demo scripts' keys) and
    the stamp of its last state [s].

    Raises
    ------
    ConfigError
        Naming `where` and the path: not a bag, no states in it.
    """
    from rosbags.highlevel import AnyReader

    from ..recording.bag_types import MSG_PACKAGE, typestore
    from ..node.stamps import seconds
    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        raise ConfigError(f"{where}: {str(path)!r}: not a rosbag2 directory (no metadata.yaml)")
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            wanted = [c for c in reader.connections
                      if c.msgtype == f"{MSG_PACKAGE}/msg/GearboxState"
                      or c.topic.rsplit("/", 1)[-1] in DRIVER_TOPICS]
            state_t, found = None, []
            for conn, _, raw in reader.messages(connections=wanted):
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.msgtype.endswith("GearboxState"):
                    state_t = seconds(msg.header)
                elif state_t is not None:   # inputs before the first state: its start
                    found.append((state_t, conn.topic.rsplit("/", 1)[-1], msg))
                else:
                    found.append((0.0, conn.topic.rsplit("/", 1)[-1], msg))
    except Exception as exc:  # noqa: BLE001 - rosbags raises many kinds for a broken bag
        raise ConfigError(f"{where}: {str(path)!r}: cannot be read ({exc})") from None
    if state_t is None:
        raise ConfigError(f"{where}: {str(path)!r}: holds no {MSG_PACKAGE}/msg/GearboxState")
    steps, now, held = [], 0.0, {"pedal": 0.0}   # the plant starts with the pedal released
    for t, topic, msg in found:
        if topic == "driver_input":
            values = {"pedal": float(msg.pedal), "brake": float(msg.brake)}
        elif topic == "road_grade":
            values = {"grade": float(msg.grade)}
        else:
            values = {"gear": int(msg.gear)}
        for key, value in values.items():
            if key != "gear" and held.get(key) == value:
                continue   # a repeat of what holds already
            held[key] = value
            steps.append({key: value, "wait": max(0.0, t - now),
                          "note": f"replayed {topic} at {t:.3f} s"})
            now = max(now, t)
    return steps, state_t
