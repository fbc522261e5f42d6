"""Benchmark of what a reader's queue costs the writer of the state: the publish of a
GearboxState with a reader of the same process that takes each one, one that takes none with
a deep queue (the state's QoS: 5000), and one that takes none with a queue of one.

Fast DDS inserts each sample into a reader's queue in order; with the queue full of samples
nobody takes, each publish costs several times more (here the publish of 1000 states, block
after block, grows while the queue fills). A lockstep container's controller, whose states
are handed over, keeps its subscription of the state with a queue of one for this reason
(``ShiftControllerNode.hand_states``), and the bench takes the states during a ~/step call
rather than after it (its own reader's queue: the receive thread's cost).

``python -m benchmarks.node.bench_state_queue [--blocks N]``
"""
import argparse
import sys
import time


def _state_bytes():
    """A GearboxState of the 8HP70 car's shape (seven elements, eight speeds), serialized."""
    from pgbox_msgs.msg import GearboxState
    from rclpy.serialization import serialize_message
    n = 7
    msg = GearboxState(clutch_name=[f"E{k}" for k in range(n)], speed=[1.0] * 8,
                       clutch_slip=[0.5] * n, clutch_torque=[10.0] * n,
                       clutch_locked=[False] * n, clutch_pressure=[1e5] * n,
                       clutch_pressure_command=[1e5] * n, clutch_fill=[1.0] * n,
                       clutch_temperature=[80.0] * n)
    return serialize_message(msg)


def measure(reader, blocks=8, per_block=1000):
    """[us] per publish of each block of `per_block` states, with `reader` one of
    ``taken``, ``deep`` (not taken, the state's QoS), ``one`` (not taken, a queue of one)."""
    import rclpy
    from pgbox_msgs.msg import GearboxState
    from rclpy.qos import HistoryPolicy, QoSProfile

    from pgbox_sim.node.polled import polled_subscription, take_one
    from pgbox_sim.node.qos import STATE_QOS
    context = rclpy.context.Context()
    rclpy.init(args=[], context=context)
    try:
        node = rclpy.create_node("bench_state_queue", context=context)
        topic = f"/pgbox_bench_state_queue/{reader}"
        pub = node.create_publisher(GearboxState, topic, STATE_QOS)
        qos = STATE_QOS if reader != "one" else QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1, reliability=STATE_QOS.reliability)
        sub = polled_subscription(node, GearboxState, topic, qos, raw=True)
        end = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.01)
        raw, take = _state_bytes(), reader == "taken"
        out = []
        for _ in range(blocks):
            t0 = time.perf_counter()
            for _ in range(per_block):
                pub.publish(raw)
                if take:
                    take_one(sub)
            out.append((time.perf_counter() - t0) / per_block * 1e6)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_state_queue", description=__doc__.split("\n")[0])
    ap.add_argument("--blocks", type=int, default=8, help="blocks of 1000 publishes each")
    args = ap.parse_args(argv)
    if args.blocks < 1:
        print(f"bench_state_queue: --blocks: {args.blocks} must be >= 1", file=sys.stderr)
        return 2
    labels = {"taken": "a reader taking each state", "deep": "a reader taking none, queue 5000",
              "one": "a reader taking none, queue 1"}
    for reader, label in labels.items():
        us = measure(reader, args.blocks)
        print(f"{label:34s} us a publish, block by block: "
              + " ".join(f"{v:.1f}" for v in us))
    return 0


if __name__ == "__main__":
    sys.exit(main())
