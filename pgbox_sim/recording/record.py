"""``pgbox-record``: record the gearbox topics to a rosbag2 directory without ``ros2 bag``.

    pgbox-record [--out DIR] [--namespace NS] [--storage mcap|sqlite3] [--duration S]
                 [--topic NAME ...] [--flush-interval S]

A real rosbag2 (metadata.yaml plus MCAP storage with the message definitions embedded, so that
``ros2 bag info/play`` and Foxglove open it), written with the rosbags library. Messages are
taken serialized (no conversion), in batches every few milliseconds, not one by one through an
executor (:mod:`~pgbox_sim.node.polled`: a recorder that woke for each state used a whole core),
and stamped with their receive time: the middleware's, on the wall clock, or the node's clock
at the take with ``--ros-args -p use_sim_time:=true`` (/clock). Stops on Ctrl-C / SIGTERM or
after ``--duration``, and always closes the bag so that it is complete. Every
``--flush-interval`` (0.5 s) what it holds goes to the file, so that a recorder killed with
SIGKILL loses at most that much: ``pgbox-sim bag-repair DIR`` makes such a bag whole
(:mod:`~pgbox_sim.recording.bag_repair`).
"""
import argparse
import signal
import sys
import time
from pathlib import Path

# topic (relative to the namespace) -> (message type, QoS name in the publishers' modules):
# every topic gearbox_sim subscribes to or publishes, and the controller's, so that a recorded
# drive holds everything needed to replay it (docs/recording.md)
GEARBOX_TOPICS = {
    "state": ("pgbox_msgs/msg/GearboxState", "state"),
    "sensors": ("pgbox_msgs/msg/SpeedSensors", "state"),
    "clutch_pressures": ("pgbox_msgs/msg/ClutchPressures", "command"),
    "input_torque": ("pgbox_msgs/msg/TorqueCommand", "command"),
    "load_torque": ("pgbox_msgs/msg/TorqueCommand", "command"),
    "driver_input": ("pgbox_msgs/msg/DriverInput", "command"),
    "road_grade": ("pgbox_msgs/msg/RoadGrade", "command"),
    "torque_reduction": ("pgbox_msgs/msg/TorqueCommand", "command"),
    "gear_request": ("pgbox_msgs/msg/GearRequest", "command"),
    "shift_status": ("pgbox_msgs/msg/ShiftStatus", "event"),
    "shift_quality": ("pgbox_msgs/msg/ShiftQuality", "event"),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", "diagnostics"),
    "/clock": ("rosgraph_msgs/msg/Clock", "clock"),
}


POLL_S = 0.005          # [s] the recorder sleeps when nothing was queued
TAKE_PER_ROUND = 1000   # messages taken per topic before the next topic's turn
DRAIN_QUIET_S = 0.3     # [s] at the end: taken until nothing has come for this long
DRAIN_MAX_S = 3.0       # [s] at the end: taken at most this long (a writer resending)
RECEIVE_DEPTH = 5000    # the recorder's queue per topic: 5 s of states at 1 kHz


def _qos_profiles():
    from rclpy.qos import QoSProfile

    from ..node.qos import CLOCK_QOS, COMMAND_QOS, EVENT_QOS, STATE_QOS
    return {"state": STATE_QOS, "command": COMMAND_QOS, "event": EVENT_QOS,
            "diagnostics": QoSProfile(depth=10), "clock": CLOCK_QOS}


def _deep(profile):
    """`profile` with a queue of at least RECEIVE_DEPTH: what a recorder held up for a while
    (a loaded machine) still finds queued. The depth is the reader's own: no publisher's QoS
    is incompatible with it."""
    from rclpy.qos import QoSProfile
    return QoSProfile(history=profile.history, depth=max(profile.depth, RECEIVE_DEPTH),
                      reliability=profile.reliability, durability=profile.durability)


def _bag_qos(profile):
    """The rosbags form of an rclpy QoS profile (what the publisher offers)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    zero = QosTime(0, 0)
    return Qos(QosHistory(int(profile.history)), profile.depth,
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               zero, zero, QosLiveliness(1), zero, False)


def message_class(msgtype):
    """The Python class of ``pkg/msg/Name``."""
    import importlib
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _full_name(ns, topic):
    if topic.startswith("/"):
        return topic
    return f"{ns.rstrip('/')}/{topic}" if ns not in ("", "/") else f"/{topic}"


def main(argv=None):
    """Entry point of ``pgbox-record``."""
    ap = argparse.ArgumentParser(prog="pgbox-record", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=None,
                    help="bag directory to create (default: bags/pgbox_<date>_<time>)")
    ap.add_argument("--namespace", default="/", help="namespace of gearbox_sim (default /)")
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--flush-interval", type=float, default=0.5, metavar="S",
                    help="write what is held to the file this often [s] (what a killed "
                         "recorder can lose)")
    ap.add_argument("--topic", action="append", default=None, metavar="NAME",
                    help=f"record only these (default: {', '.join(GEARBOX_TOPICS)})")
    args, ros_args = ap.parse_known_args(argv)
    out = Path(args.out or time.strftime("bags/pgbox_%Y%m%d_%H%M%S"))
    topics = args.topic or list(GEARBOX_TOPICS)
    unknown = [t for t in topics if t not in GEARBOX_TOPICS]
    if unknown:
        print(f"pgbox-record: --topic {unknown[0]!r} is not a gearbox topic "
              f"({', '.join(GEARBOX_TOPICS)})", file=sys.stderr)
        return 2
    if out.exists():
        print(f"pgbox-record: --out {out}: exists already; give a new directory",
              file=sys.stderr)
        return 2
    if not args.flush_interval > 0:
        print(f"pgbox-record: --flush-interval {args.flush_interval}: must be > 0",
              file=sys.stderr)
        return 2
    if args.duration is not None and not args.duration > 0:
        print(f"pgbox-record: --duration {args.duration}: must be > 0", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosbags.rosbag2 import StoragePlugin, Writer

    from .bag_repair import flush
    from .bag_types import typestore
    from ..node.polled import hand_back, polled_subscription, take_queued

    store = typestore()
    qos = _qos_profiles()
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = Writer(out, version=9, storage_plugin=StoragePlugin[args.storage.upper()])
    writer.open()
    rclpy.init(args=["pgbox_record", *ros_args])
    node = rclpy.create_node("pgbox_record", namespace=args.namespace)
    counts = {}
    stop = []

    def handler(signum, _frame):
        stop.append(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    clock = node.get_clock()
    sim_time = node.get_parameter("use_sim_time").value
    taken = []   # (subscription, connection, topic)
    for rel in topics:
        msgtype, qos_name = GEARBOX_TOPICS[rel]
        name = _full_name(args.namespace, rel)
        conn = writer.add_connection(name, msgtype, typestore=store,
                                     offered_qos_profiles=[_bag_qos(qos[qos_name])])
        counts[name] = 0
        sub = polled_subscription(node, message_class(msgtype), name,
                                  _deep(qos[qos_name]), raw=True)
        taken.append((sub, conn, name))

    def take_round():
        """Write what is queued on every topic, in the order of its receive stamps; returns
        how many messages were written."""
        batch = []
        for sub, conn, name in taken:
            for raw, info in take_queued(sub, TAKE_PER_ROUND):
                stamp = info.get("received_timestamp", 0)
                if sim_time or not stamp:
                    stamp = clock.now().nanoseconds
                batch.append((stamp, conn, raw))
                counts[name] += 1
        batch.sort(key=lambda e: e[0])
        for stamp, conn, raw in batch:
            writer.write(conn, stamp, raw)
        return len(batch)

    executor = SingleThreadedExecutor()
    executor.add_node(node)   # its services, and /clock for the node's clock in sim time
    print(f"pgbox-record: recording {len(topics)} topics to {out} ({args.storage})", flush=True)
    end = None if args.duration is None else time.monotonic() + args.duration
    next_flush = time.monotonic() + args.flush_interval
    try:
        while not stop and rclpy.ok() and (end is None or time.monotonic() < end):
            if not take_round():
                executor.spin_once(timeout_sec=POLL_S)
            if time.monotonic() >= next_flush:
                if not flush(writer):
                    print("pgbox-record: this rosbags writer cannot be flushed; a killed "
                          "recorder loses its bag", file=sys.stderr)
                    next_flush = float("inf")
                else:
                    next_flush += args.flush_interval
        # take what is delivered and what is still being resent (a writer resends what a
        # reader behind a burst missed at its next heartbeat), until nothing has come for
        # DRAIN_QUIET_S, then close
        quiet = time.monotonic() + DRAIN_QUIET_S
        give_up = time.monotonic() + DRAIN_MAX_S
        while rclpy.ok() and time.monotonic() < min(quiet, give_up):
            if take_round():
                quiet = time.monotonic() + DRAIN_QUIET_S
            else:
                executor.spin_once(timeout_sec=0.01)
    finally:
        writer.close()
        hand_back(node, [sub for sub, _, _ in taken])
        node.destroy_node()
        rclpy.try_shutdown()
    total = sum(counts.values())
    print(f"pgbox-record: wrote {total} messages to {out}: " +
          ", ".join(f"{k} {v}" for k, v in counts.items() if v), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
