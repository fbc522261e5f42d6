"""Whether two checkouts give the same results to the last bit: a fingerprint of the bundled
suites' offline records (every column of every case's states, its events, phases, faults,
diagnostics and shift reports) and of the bags of a ROS run (every message's bytes, topic by
topic, in order), written by one checkout and compared against another's.

Used to show that a change which should not change behaviour (a move of modules, a faster
path) does not::

    python -m benchmarks.testbench.same_results --out before.json            # old checkout
    python -m benchmarks.testbench.same_results --out after.json --against before.json

``--bags DIR`` (repeated for several runs) adds the bags of ``pgbox-sim test SUITE --out DIR --keep-bags all``: the bags of
ROS runs are fingerprinted by their messages' fields (the states, the shift status, the
bench's inputs), which lockstep makes the same run after run. It imports the test bench from
where the checkout it runs in keeps it (``pgbox_sim.testbench`` or, before the move,
``pgbox_sim.tools``).
"""
import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

SUITES = ("config/tests/zf_8hp70_car.yaml", "config/tests/zf_8hp70_car_faults.yaml",
          "config/tests/zf_8hp70_car_thermal.yaml")


def _bench():
    """(load_suite, run_case) from wherever this checkout keeps them."""
    try:
        from pgbox_sim.testbench.suite_file import load_suite
        from pgbox_sim.testbench.suite_offline import run_case
    except ImportError:   # the layout before the test bench had a room of its own
        from pgbox_sim.tools.suite_file import load_suite
        from pgbox_sim.tools.suite_offline import run_case
    return load_suite, run_case


def _digest(value):
    """A SHA-256 of `value`: an array by its dtype, shape and bytes, anything else by repr."""
    h = hashlib.sha256()
    if isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    else:
        h.update(repr(value).encode())
    return h.hexdigest()[:16]


def record_fingerprints(suite_paths):
    """{suite: {case: {field: digest}}} of every case of `suite_paths`, run offline."""
    load_suite, run_case = _bench()
    out = {}
    for path in suite_paths:
        suite = load_suite(Path(path))
        cases = {}
        for case in suite.cases:
            record = run_case(suite, case)
            cases[case.name] = {k: _digest(v) for k, v in sorted(record.items())
                                if k != "gearbox"}
        out[str(path)] = cases
    return out


def _fields(value, h):
    """Feed `value` (a message as rosbags gives it, with its nested messages and arrays) to
    the hash `h` field by field: a message's CDR bytes carry padding that rclpy leaves as it
    finds it, so two runs' bytes of the same message may differ where no field does."""
    if isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif hasattr(value, "__dataclass_fields__"):
        for name in value.__dataclass_fields__:
            _fields(getattr(value, name), h)
    elif isinstance(value, (list, tuple)):
        h.update(f"[{len(value)}".encode())
        for item in value:
            _fields(item, h)
    elif isinstance(value, float):
        h.update(np.float64(value).tobytes())
    else:
        h.update(repr(value).encode())


def bag_fingerprints(folder):
    """{bag: {topic: [count, digest]}} of every bag below `folder`: each topic's messages, field
    by field, in the order they were recorded (the topic's namespace, which names the case,
    cut)."""
    from rosbags.rosbag2 import Reader
    try:
        from pgbox_sim.recording.bag_types import typestore
    except ImportError:   # before the move
        from pgbox_sim.ros.bag_types import typestore
    store = typestore()
    out = {}
    for bag in sorted(p.parent for p in Path(folder).rglob("metadata.yaml")):
        topics = {}
        with Reader(bag) as reader:
            for conn in reader.connections:
                h = hashlib.sha256()
                n = 0
                for _, _, raw in reader.messages(connections=[conn]):
                    _fields(store.deserialize_cdr(raw, conn.msgtype), h)
                    n += 1
                topics[conn.topic.rsplit("/", 1)[-1]] = [n, h.hexdigest()[:16]]
        out[str(bag.relative_to(folder))] = topics
    return out


def differences(a, b, where=""):
    """The paths at which two fingerprints differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        found = []
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                found.append(f"{where}/{key}: only in {'after' if key not in a else 'before'}")
            else:
                found += differences(a[key], b[key], f"{where}/{key}")
        return found
    return [] if a == b else [f"{where}: {a} != {b}"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="the fingerprint written (JSON)")
    ap.add_argument("--against", help="a fingerprint of another checkout to compare with")
    ap.add_argument("--suite", action="append", help="a suite file (default: the bundled ones)")
    ap.add_argument("--bags", action="append", default=[],
                    help="the --out of a ROS run (pgbox-sim test --keep-bags all); repeat for more")
    ap.add_argument("--no-records", action="store_true", help="only the bags")
    args = ap.parse_args(argv)
    print_ = print
    found = {}
    if not args.no_records:
        found["records"] = record_fingerprints(args.suite or SUITES)
    for folder in args.bags:
        found.setdefault("bags", {}).update(
            {f"{Path(folder).name}/{k}": v for k, v in bag_fingerprints(folder).items()})
    Path(args.out).write_text(json.dumps(found, indent=1, sort_keys=True))
    n_cases = sum(len(c) for c in found.get("records", {}).values())
    n_bags = len(found.get("bags", {}))
    print_(f"fingerprinted {n_cases} offline cases and {n_bags} bags into {args.out}")
    if args.against:
        before = json.loads(Path(args.against).read_text())
        before = {k: v for k, v in before.items() if k in found}
        diff = differences(before, found)
        for line in diff:
            print_("DIFFERS " + line)
        fields = sum(len(f) for c in found.get("records", {}).values() for f in c.values())
        topics = sum(len(t) for t in found.get("bags", {}).values())
        print_(f"against {args.against}: {fields} record fields, {topics} bag topics; "
               f"{len(diff)} differ")
        return 1 if diff else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
