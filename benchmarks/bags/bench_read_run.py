"""Benchmark of reading bags back (:func:`~pgbox_sim.recording.bag.read_run`): the states read by
their layouts (:mod:`~pgbox_sim.recording.bag_rows`, the default) against each one deserialized by
rosbags, the two results compared.

``python -m benchmarks.bags.bench_read_run BAG [BAG ...]`` (a directory of bags, such as a
suite's ``out/bags``, counts as the bags in it). Exit status 1 where the two readings differ,
2 for a path that is no bag.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

from pgbox_sim.recording.bag import read_run


def _bags(paths):
    out = []
    for p in map(Path, paths):
        if (p / "metadata.yaml").is_file():
            out.append(p)
        elif p.is_dir():
            out += sorted(d for d in p.iterdir() if (d / "metadata.yaml").is_file())
    return out


def _same(a, b):
    return (a["stream"].keys() == b["stream"].keys()
            and all(np.array_equal(a["stream"][k], b["stream"][k], equal_nan=True)
                    for k in a["stream"])
            and a["faults"] == b["faults"] and a["requests"] == b["requests"]
            and a["states"] == b["states"] and len(a["quality"]) == len(b["quality"]))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_read_run", description=__doc__.split("\n\n")[0])
    ap.add_argument("bags", nargs="+")
    args = ap.parse_args(argv)
    bags = _bags(args.bags)
    if not bags:
        print(f"bench_read_run: {args.bags[0]}: no rosbag2 directory (metadata.yaml) there",
              file=sys.stderr)
        return 2
    by_layout = deserialized = 0.0
    states, differ = 0, []
    for path in bags:
        t0 = time.process_time()
        fast = read_run(path)
        t1 = time.process_time()
        slow = read_run(path, layouts=False)
        t2 = time.process_time()
        by_layout, deserialized = by_layout + t1 - t0, deserialized + t2 - t1
        states += fast["states"]
        if not _same(fast, slow):
            differ.append(path.name)
    print(f"{len(bags)} bags, {states} states: by layouts {by_layout:.2f} s of CPU "
          f"({by_layout / states * 1e6:.1f} us a state), deserialized {deserialized:.2f} s "
          f"({deserialized / states * 1e6:.1f} us a state): {deserialized / by_layout:.1f}x; "
          + (f"DIFFERENT in {', '.join(differ)}" if differ else "the same results"))
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
