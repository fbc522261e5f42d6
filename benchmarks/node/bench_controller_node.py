"""What the example controller node computes per state, without the middleware: the states of a
recorded case fed to the node's state handler in this process, one after another.

    pgbox-sim test config/tests/zf_8hp70_car.yaml --case part_load_upshifts --out out/t
    python -m benchmarks.node.bench_controller_node out/t/bags/part_load_upshifts [--profile]

Each state is given as the polled node takes it: its bytes, read by the node's own reader
(``FixedLayoutReader``), then handled. Prints the time per state [us] of the read and the
handler (its checks, the shift controller, the live meter, building and publishing the
reply), the least of ``--repeat`` passes (a preempted VM lengthens some). With ``--profile``
also the functions that take it, by cProfile (which adds its own cost per call). Against the lockstep round trip of a tick
(docs/measured.md), the rest is the wait on the other processes.
"""
import argparse
import cProfile
import io
import pstats
import sys
import time
from pathlib import Path


def _parameters(params_set):
    """The node's parameters of `params_set` over the defaults, as rclpy Parameters."""
    from rclpy.parameter import Parameter

    from pgbox_sim.testbench.suite_offline import example_values
    return [Parameter(k, value=v) for k, v in
            example_values(params_set, {"reply_every_state": True}).items()]


def states_of(bag, limit):
    """The serialized GearboxState messages of the bag's state topic (at most `limit`)."""
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic.endswith("/state")]
        for _, _, raw in reader.messages(connections=conns):
            out.append(bytes(raw))
            if len(out) >= limit:
                break
    return out


def measure(bag, params_set="zf_8hp70_car", limit=20000, profile=False, repeat=1):
    """(us per state, states, the profile's text or None) of the node's read and handler
    over the bag's states: the least of `repeat` passes, each with a node of its own."""
    import rclpy
    from pgbox_sim.controller_node.shift_controller_node import ShiftControllerNode
    raws = states_of(bag, limit)
    if not raws:
        raise SystemExit(f"bench_controller_node: {bag}: no GearboxState messages")
    context = rclpy.context.Context()
    rclpy.init(args=[], context=context)
    best, prof = float("inf"), None
    try:
        for _ in range(max(1, repeat)):
            node = ShiftControllerNode(parameter_overrides=_parameters(params_set),
                                       context=context)
            try:
                read, handle = node._state_reader.read, node._on_state
                prof = cProfile.Profile() if profile else None
                t0 = time.perf_counter()
                if prof:
                    prof.enable()
                for raw in raws:
                    handle(read(raw))
                if prof:
                    prof.disable()
                best = min(best, (time.perf_counter() - t0) / len(raws) * 1e6)
            finally:
                node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    per_state = best
    text = None
    if prof:
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(15)
        text = buf.getvalue()
    return per_state, len(raws), text


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_controller_node", description=__doc__.split("\n")[0])
    ap.add_argument("bag", help="a bag of a bench case (its directory)")
    ap.add_argument("--params", default="zf_8hp70_car", help="the controller's parameter set")
    ap.add_argument("--states", type=int, default=20000, help="states fed, at most")
    ap.add_argument("--profile", action="store_true", help="also the functions, by cProfile")
    ap.add_argument("--repeat", type=int, default=1, help="passes; the least is printed")
    args = ap.parse_args(argv)
    if not Path(args.bag).exists():
        print(f"bench_controller_node: bag {args.bag!r} does not exist", file=sys.stderr)
        return 2
    per_state, n, text = measure(args.bag, args.params, args.states, args.profile,
                                 args.repeat)
    print(f"the example controller node's state read and handler: {per_state:.1f} us a state "
          f"({n} states{', under cProfile' if args.profile else ''}"
          f"{f', the least of {args.repeat} passes' if args.repeat > 1 else ''})")
    if text:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
