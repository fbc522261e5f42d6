"""Cost of each bundled transmission (part of ``make bench``).

    python -m benchmarks.model.bench_boxes [--no-node]

Per box, in one run: the model's start-up (read the file, derive the topology, build the
per-mode matrices), the model step on the box's shift scenario (median and p99 [us], and the
median against the paper's six-speed on its 3->4 upshift, measured in the same run), and the
node's start as a process: from launch to its first published state. Then the car's step
with its driveline against without (zf_8hp70_car_driveline against zf_8hp70_car, the plant
held in 2nd at part load, alternately in rounds: a ratio per round).
"""
import argparse
import os
import subprocess
import sys
import time

import numpy as np

from pgbox_sim.model.config_files import config_path
from pgbox_sim.model.gearbox_file import bundled_gearboxes, load_gearbox
from pgbox_sim.model.modes import ModeTable
from pgbox_sim.model.powertrain import load_powertrain
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.analysis.step_bench import REPEATS, step_costs
from benchmarks.model.bench_thermal import step_cost

#: The car without and with its driveline (issue: the step with it <= 1.3x)
DRIVELINE_PLANTS = ("zf_8hp70_car", "zf_8hp70_car_driveline")

PAPER_SCENARIO = ("six_speed", "upshift_3_4")


def shift_scenario(box):
    """The box's first upshift scenario in config/scenarios/<box>/, or None."""
    found = sorted(config_path("scenarios", box).glob("upshift_*.yaml"))
    return found[0] if found else None


def startup_ms(box):
    """[ms] to read the gearbox file and build every per-mode matrix (median of 5)."""
    walls = []
    for _ in range(5):
        t0 = time.perf_counter()
        gb = load_gearbox(box)
        ModeTable(gb, 1e-3)
        walls.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(walls))


def node_start_s(box):
    """[s] from launching gearbox_sim on `box` (lockstep) to its first state after one step."""
    code = (
        "import sys, time, rclpy\n"
        "from pgbox_msgs.msg import GearboxState\n"
        "from pgbox_msgs.srv import Step\n"
        "from pgbox_sim.node.qos import STATE_QOS\n"
        "rclpy.init(); n = rclpy.create_node('bench_boxes', namespace='/bench_boxes')\n"
        "got = []; n.create_subscription(GearboxState, 'state', got.append, STATE_QOS)\n"
        "c = n.create_client(Step, 'gearbox_sim/step')\n"
        "t0 = float(sys.argv[1])\n"
        "assert c.wait_for_service(timeout_sec=30.0)\n"
        "while n.count_publishers('/bench_boxes/state') < 1: rclpy.spin_once(n, timeout_sec=0.01)\n"
        # the state, not the answer, is waited for: an answer to a client not matched yet is
        # dropped (rmw_fastrtps), the tick's state is not
        "c.call_async(Step.Request(ticks=1))\n"
        "while not got: rclpy.spin_once(n, timeout_sec=0.01)\n"
        "print(time.time() - t0)\n")
    t0 = time.time()
    node = subprocess.Popen([sys.executable, "-m", "pgbox_sim.node.gearbox_node", "--ros-args",
                             "-r", "__ns:=/bench_boxes", "-p", f"gearbox_config:={box}",
                             "-p", "clock_mode:=lockstep"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run([sys.executable, "-c", code, str(t0)], capture_output=True,
                             text=True, timeout=60)
        return float(out.stdout.strip().splitlines()[-1])
    finally:
        node.send_signal(2)
        node.wait(timeout=10)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-node", action="store_true", help="skip the node start-up figures")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "61")
    paper = load_scenario(config_path("scenarios", *PAPER_SCENARIO).with_suffix(".yaml"))
    base = float(np.median(np.concatenate([step_costs(paper) for _ in range(REPEATS)])))
    print(f"{'box':<10} {'elements':>8} {'modes':>6} {'start-up':>9} {'scenario':<26} "
          f"{'step p50':>9} {'p99':>7} {'vs paper':>8} {'node start':>10}")
    for box in bundled_gearboxes():
        gb = load_gearbox(box)
        path = shift_scenario(box)
        if box == PAPER_SCENARIO[0]:
            path = config_path("scenarios", *PAPER_SCENARIO).with_suffix(".yaml")
        if path is None:
            continue
        costs = np.concatenate([step_costs(load_scenario(path)) for _ in range(REPEATS)])
        median = float(np.median(costs))
        node = "" if args.no_node else f"{node_start_s(box):9.2f}s"
        print(f"{box:<10} {gb.n_clutches:>8} {2 ** gb.n_clutches:>6} {startup_ms(box):7.1f}ms "
              f"{path.stem:<26} {median:7.2f}us {np.percentile(costs, 99):5.1f}us "
              f"{median / base:7.2f}x {node:>10}")
    print(f"paper's six-speed 3->4 step median in this run: {base:.2f} us")
    driveline_ratio()
    return 0


def driveline_ratio(rounds=REPEATS, steps=5000):
    """The car's step with its driveline over without, per round and the median; printed."""
    rigid, soft = (load_powertrain(name) for name in DRIVELINE_PLANTS)
    ratios = []
    for k in range(rounds):
        a, b = step_cost(rigid, steps), step_cost(soft, steps)
        ratios.append(b / a)
        print(f"car step, round {k + 1}: {a:.1f} us rigid, {b:.1f} us with the driveline: "
              f"{b / a:.2f}x")
    print(f"car step with the driveline / without: median {float(np.median(ratios)):.2f}x")
    return float(np.median(ratios))


if __name__ == "__main__":
    sys.exit(main())
