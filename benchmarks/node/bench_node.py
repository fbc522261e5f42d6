"""Benchmark of gearbox_sim at its rate with a subscriber in another process.

    python -m benchmarks.node.bench_node [--seconds 60] [--executor single_threaded]
    python -m benchmarks.node.bench_node --compare-executors [--seconds 20]
    python -m benchmarks.node.bench_node --rates 1000,2000,5000 [--seconds 10]
    python -m benchmarks.node.bench_node --soak 600

The node runs in its own process; this process subscribes to the state stream (period seen by
the subscriber, steps missing from the stamps), commands a tiny pressure to an open element
(``--element``, the paper box's F6 by default; D on the 8HP70 car) every 50 ms with a
unique value (command-to-state latency: from the command's stamp to the first state carrying
it), reads the node's diagnostics (achieved rate, in-node publish lateness, overruns) and its
CPU and memory from /proc.

Before the node starts, the same loop shape runs with no ROS and no model
(:func:`pgbox_sim.node.loop_timing.machine_floor`): the lateness this machine gives any 1 kHz
user-space loop in this run. The targets are judged against it (the last line): in-node
lateness p99 <= max(1.5 x floor p99, floor p99 + 0.3 ms), tick work p50 <= 60 us, node CPU
<= 15 %, command-to-state latency p99 <= 2.5 ms, rate 100 %, no state missing.

``--soak S`` runs the node with the example shift controller for S seconds, shifting 3->4->3
without end (a request on each shift's end): states missing, RSS growth after the first
minute, the drift of simulated against wall time, the diagnostics' lateness windows at the
start and the end; one line of figures.
"""
import argparse
import os
import subprocess
import sys
import time

import numpy as np

from benchmarks.proc_stats import cpu_seconds, rss_mib

EXECUTORS = ("single_threaded", "events", "inline")
TARGET_TICK_P50_US = 60.0
TARGET_CPU_PCT = 15.0
TARGET_LATENCY_P99_MS = 2.5
SOAK_WARM_S = 60.0     # RSS growth counts from here
DRIFT_WINDOW_S = 10.0
# [N*m] load after each soak shift: in 4th the box slows down until 4->3 fits (input under the
# controller's 240 rad/s), in 3rd it speeds up again (the paper box's input characteristic)
SOAK_LOAD_NM = {4: 9000.0, 3: 2500.0}  # drift: median offset of the last window against the first


def _stop(proc, name):
    proc.send_signal(2)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:   # the EventsExecutor of the 7.1.6 wheels ignores SIGINT
        print(f"{name} did not stop on SIGINT within 10 s: killed", file=sys.stderr)
        proc.kill()
        proc.wait()


def measure(executor="single_threaded", seconds=60.0, rate_hz=1000.0, floor_seconds=None,
            priority=None, spin_wait_us=0, soak=False, params=(), cpu_latency_us=None,
            element="F6"):
    """One run: the machine floor, then the node for `seconds` with this process subscribed.

    Parameters
    ----------
    executor : str
        The node's ``executor`` parameter.
    seconds : float
        Measured duration [s] (after the first state and half a second of warm-up).
    rate_hz : float
        The node's ``rate_hz``.
    floor_seconds : float, optional
        Duration of the machine-floor loop [s] (default: a quarter of `seconds`, at most 30).
    priority, spin_wait_us : int
        The node's ``realtime_priority`` (None: the node's default) and ``spin_wait_us``.
    soak : bool
        Run the example shift controller as well and keep it shifting 3->4->3.
    params : sequence of str
        More ``name:=value`` parameters of the node (the levers: ``publish_serialized:=false``,
        ``gc_every_ticks:=0``).
    cpu_latency_us : int, optional
        The node's ``cpu_dma_latency_us`` (None: the node's default). The machine floor is
        measured holding the same request, so that both loops run on the same idle states.

    Returns
    -------
    dict
        The figures (see :func:`report`).
    """
    from pgbox_sim.node.cpu_latency import CpuLatencyRequest
    from pgbox_sim.node.gearbox_params import default
    from pgbox_sim.node.loop_timing import machine_floor
    floor_s = floor_seconds if floor_seconds is not None else min(30.0, seconds / 4.0)
    if cpu_latency_us is None:
        cpu_latency_us = default("cpu_dma_latency_us")
    with CpuLatencyRequest(cpu_latency_us) as request:   # released before the node starts
        floor = machine_floor(floor_s, rate_hz=rate_hz) if floor_s > 0 else None
        floor_request = request.status()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "59")
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from pgbox_msgs.msg import (ClutchPressures, GearboxState, GearRequest, ShiftStatus,
                                TorqueCommand)
    from pgbox_sim.node.qos import COMMAND_QOS, EVENT_QOS, STATE_QOS
    from pgbox_sim.node.stamps import seconds as stamp_s, set_stamp

    ros = ["--ros-args", "-r", "__ns:=/bench"]
    node_proc = subprocess.Popen(
        [sys.executable, "-m", "pgbox_sim.node.gearbox_node", *ros,
         *(("-p", f"realtime_priority:={priority}") if priority is not None else ()),
         "-p", "command_timeout:=100.0",
         "-p", f"spin_wait_us:={spin_wait_us}", "-p", f"executor:={executor}",
         "-p", f"rate_hz:={float(rate_hz)}", "-p", f"cpu_dma_latency_us:={cpu_latency_us}",
         *(a for p in params for a in ("-p", p))])
    ctl_proc = None
    if soak:   # the example controller on the node's plant, with its parameter set if bundled
        ctl_proc = subprocess.Popen([sys.executable, "-m", "pgbox_sim.controller_node.shift_controller_node",
                                     *ros, *_controller_args(params)], stdout=subprocess.DEVNULL)
    if not rclpy.ok():
        rclpy.init()
    node = rclpy.create_node("bench_client", namespace="/bench")
    arrivals, stamps, latency, diags = [], [], [], []
    received, latency_rx = [], []   # the same at the subscriber's DDS receive, before Python
    pending, probe = {}, []   # probe: the element's index in the states
    shifts = {"done": 0, "failed": 0, "refused": 0}
    want = {"gear": 4, "at": None}

    def on_state(msg, info):
        now = time.time()
        arrivals.append(time.perf_counter())
        received.append(info["received_timestamp"] * 1e-9)  # [s] DDS receive, system clock
        stamps.append(stamp_s(msg.header))
        if not probe:
            probe.append(list(msg.clutch_name).index(element))
        # the setpoint the state carries (the pressure itself where there are no hydraulics)
        p6 = msg.clutch_pressure_command[probe[0]]
        if p6 in pending:
            sent = pending.pop(p6)
            latency.append(now - sent)
            latency_rx.append(received[-1] - sent)

    def on_status(msg):
        if msg.event in shifts:
            shifts[msg.event] += 1
            if msg.event == "done":   # a load that takes the speeds to where the next shift fits
                load = TorqueCommand(torque=SOAK_LOAD_NM[msg.to_gear])
                set_stamp(load.header, time.time())
                load_pub.publish(load)
                want["gear"] = 3 if msg.to_gear == 4 else 4
            want["at"] = time.monotonic() + (0.5 if msg.event == "done" else 1.0)

    node.create_subscription(GearboxState, "state", on_state, STATE_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: diags.append((time.monotonic(), {
                                 kv.key: kv.value for kv in m.status[0].values}))
                             if m.status and m.status[0].name == "gearbox_sim: loop" else None, 10)
    pub = node.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
    req_pub = node.create_publisher(GearRequest, "gear_request", COMMAND_QOS)
    load_pub = node.create_publisher(TorqueCommand, "load_torque", COMMAND_QOS)
    node.create_subscription(ShiftStatus, "shift_status", on_status, EVENT_QOS)
    end = time.monotonic() + 30.0
    while not arrivals and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    warm = time.monotonic() + (2.0 if soak else 0.5)   # states queued now must not count
    while time.monotonic() < warm:
        rclpy.spin_once(node, timeout_sec=0.002)
    arrivals.clear(), stamps.clear(), diags.clear(), received.clear()
    cpu0, rss0, t0 = cpu_seconds(node_proc.pid), rss_mib(node_proc.pid), time.monotonic()
    rss_warm = None
    want["at"] = t0
    k, next_cmd = 0, time.monotonic()
    while time.monotonic() - t0 < seconds:
        now = time.monotonic()
        if soak:
            if want["at"] is not None and now >= want["at"]:
                req_pub.publish(GearRequest(gear=want["gear"]))
                want["at"] = now + 3.0   # asked again unless the shift reports first
            if rss_warm is None and now - t0 >= SOAK_WARM_S:
                rss_warm = rss_mib(node_proc.pid)
        elif now >= next_cmd:
            k += 1
            value = float(k)  # [Pa]: negligible friction on the open element
            msg = ClutchPressures(name=[element], pressure=[value])
            set_stamp(msg.header, time.time())
            pending[value] = stamp_s(msg.header)
            pub.publish(msg)
            next_cmd += 0.05
        rclpy.spin_once(node, timeout_sec=0.002)
    wall = time.monotonic() - t0
    cpu = 100.0 * (cpu_seconds(node_proc.pid) - cpu0) / wall
    rss1 = rss_mib(node_proc.pid)
    for proc, name in ((ctl_proc, "shift_controller"), (node_proc, "gearbox_sim")):
        if proc is not None:
            _stop(proc, name)
    node.destroy_node()

    st, rx = np.array(stamps), np.array(received)
    last = diags[-1][1] if diags else {}
    out = dict(executor=executor, rate_hz=rate_hz, wall=wall, states=len(st),
               missing=int(np.sum(np.round(np.diff(st) * rate_hz) - 1)) if len(st) > 1 else -1,
               cpu=cpu, rss0=rss0, rss1=rss1, floor=floor, floor_s=floor_s, diag=last,
               floor_request=floor_request,
               period=np.diff(arrivals) * 1e3, period_rx=np.diff(rx) * 1e3,
               latency=np.array(latency) * 1e3, latency_rx=np.array(latency_rx) * 1e3)
    for q in ("p50", "p99", "max"):
        out[f"late_{q}"] = float(last.get(f"publish_lateness_us_{q}_run", "nan"))
    out["tick_p50"] = float(last.get("tick_compute_us_p50_run", "nan"))
    out["tick_p99"] = float(last.get("tick_compute_us_p99_run", "nan"))
    out["wake_p99"] = float(last.get("wake_lateness_us_p99_run", "nan"))
    out["overruns"] = int(last.get("deadline_overruns", -1))
    if soak:
        offset = rx - st   # [s] wall (receive) minus simulated time of each state
        window = (rx - rx[0]) if len(rx) else rx
        first = offset[window <= DRIFT_WINDOW_S]
        final = offset[window >= window[-1] - DRIFT_WINDOW_S] if len(rx) else offset
        out.update(rss_warm=rss_warm if rss_warm is not None else rss0,
                   drift_ms=(np.median(final) - np.median(first)) * 1e3 if len(rx) else np.nan,
                   shifts=dict(shifts),
                   windows=[(t - t0, float(d.get("period_jitter_us_p99", "nan")),
                             float(d.get("step_compute_us_mean", "nan"))) for t, d in diags])
    return out


def _pct(a, q):
    return float(np.percentile(a, q)) if len(a) else float("nan")


def targets(r):
    """The targets of one run against its own machine floor: ``{name: (value, limit, ok)}``."""
    floor = r["floor"]["p99"] * 1e6 if r["floor"] else float("nan")
    late_limit = max(1.5 * floor, floor + 300.0)
    rate = 100.0 * r["states"] / r["wall"] / r["rate_hz"]
    return {"late_us_p99": (r["late_p99"], late_limit, r["late_p99"] <= late_limit),
            "tick_us_p50": (r["tick_p50"], TARGET_TICK_P50_US, r["tick_p50"] <= TARGET_TICK_P50_US),
            "cpu_pct": (r["cpu"], TARGET_CPU_PCT, r["cpu"] <= TARGET_CPU_PCT),
            "latency_ms_p99": (_pct(r["latency"], 99), TARGET_LATENCY_P99_MS,
                               _pct(r["latency"], 99) <= TARGET_LATENCY_P99_MS),
            "rate_pct": (rate, 99.9, rate >= 99.9),
            "missing": (r["missing"], 0, r["missing"] == 0)}


def report(r):
    """Print one run's figures; the last line is the targets, each with its limit."""
    wall, st = r["wall"], r["states"]
    print(f"executor {r['executor']}, {r['rate_hz']:g} Hz: {st} states in {wall:.1f} s: "
          f"{st / wall:.1f} Hz received; {r['missing']} steps missing from the stream")
    print(f"in-node publish lateness [us] (whole run): p50 {r['late_p50']:.0f}  "
          f"p99 {r['late_p99']:.0f}  max {r['late_max']:.0f}; overruns {r['overruns']}")
    print(f"  of which: wake-up behind the deadline p99 {r['wake_p99']:.0f}, tick work (step + "
          f"state + publish) p50 {r['tick_p50']:.0f} p99 {r['tick_p99']:.0f}; collector runs "
          f"between ticks {r['diag'].get('loop_collections')} (longest "
          f"{r['diag'].get('loop_collection_us_max')} us)")
    floor = r["floor"]
    if floor is not None:
        print(f"machine floor, same loop without ROS or model ({r['floor_s']:.0f} s) [us]: "
              f"p50 {floor['p50'] * 1e6:.0f}  p99 {floor['p99'] * 1e6:.0f}  "
              f"max {floor['max'] * 1e6:.0f}; overruns {floor['overruns']}; "
              f"longest gap of a busy loop {floor['longest_gap'] * 1e3:.1f} ms")
    print(f"CPU latency request: floor {r['floor_request']}, node "
          f"{r['diag'].get('cpu_latency_request', '?')}")
    print(f"subscriber period [ms]: p50 {_pct(r['period'], 50):.3f}  p99 "
          f"{_pct(r['period'], 99):.3f}  max {np.max(r['period'], initial=0):.3f}")
    if len(r["latency"]):
        print(f"command-to-state latency [ms]: p50 {_pct(r['latency'], 50):.3f}  "
              f"p99 {_pct(r['latency'], 99):.3f}  ({r['latency'].size} commands)")
        print(f"  at the subscriber's DDS receive (before its Python callback): period p50 "
              f"{_pct(r['period_rx'], 50):.3f} p99 {_pct(r['period_rx'], 99):.3f} ms; "
              f"latency p50 {_pct(r['latency_rx'], 50):.3f} p99 {_pct(r['latency_rx'], 99):.3f} ms")
    print(f"node CPU {r['cpu']:.0f} %, RSS {r['rss0']:.1f} -> {r['rss1']:.1f} MiB")
    parts = [f"{name}={value:.{0 if name in ('missing', 'late_us_p99', 'tick_us_p50') else 2}f}"
             f"({'<=' if name not in ('rate_pct',) else '>='}{limit:g} {'ok' if ok else 'MISSED'})"
             for name, (value, limit, ok) in targets(r).items()]
    print("targets: " + " ".join(parts))


def soak_report(r):
    """Print the soak's figures: one line."""
    w = r["windows"]
    first = [p for t, p, _ in w if t <= SOAK_WARM_S]
    final = [p for t, p, _ in w if t >= r["wall"] - SOAK_WARM_S]
    print(f"soak_s={r['wall']:.0f} states={r['states']} missing={r['missing']} "
          f"shifts_done={r['shifts']['done']} failed={r['shifts']['failed']} "
          f"refused={r['shifts']['refused']} "
          f"rss_growth_after_{SOAK_WARM_S:.0f}s_mib={r['rss1'] - r['rss_warm']:.2f} "
          f"drift_ms={r['drift_ms']:.3f} "
          f"window_late_us_p99_first_min={np.median(first) if first else float('nan'):.0f} "
          f"last_min={np.median(final) if final else float('nan'):.0f} "
          f"late_us_p99_run={r['late_p99']:.0f} overruns={r['overruns']} cpu_pct={r['cpu']:.0f}")


def _controller_args(params):
    """The soak's shift controller's ROS arguments: the node's ``gearbox_config`` and, where
    config/params/<plant>/ holds a set of that name, its parameters."""
    from pathlib import Path

    from pgbox_sim.model.config_files import config_path
    given = dict(p.split(":=", 1) for p in params)
    plant = given.get("gearbox_config")
    if not plant:
        return []
    out = ["-p", f"gearbox_config:={plant}"]
    own = config_path("params", Path(plant).stem, "shift_controller.yaml")
    if own.is_file():
        out = ["--params-file", str(config_path("params", "shift_controller.yaml")),
               "--params-file", str(own), *out]
    return out


def probe_element(plant, params):
    """The first friction element open in the node's initial gear on `plant` (None: the
    node's default box), not a one-way clutch nor the service brake: the one whose command
    the latency probe times."""
    from pgbox_sim.model.powertrain import load_powertrain
    from pgbox_sim.model.vehicle import BRAKE
    from pgbox_sim.node.gearbox_params import PARAMETERS
    given = {p.name: p.default for p in PARAMETERS}
    given.update(p.split(":=", 1) for p in params)
    gb = load_powertrain(plant or given["gearbox_config"]).gearbox
    closed = gb.gears[int(given["initial_gear"])]
    return next(name for i, name in enumerate(gb.clutch_names)
                if i not in closed and not gb.free_direction[i] and name != BRAKE)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate-hz", type=float, default=1000.0, help="the node's rate_hz")
    ap.add_argument("--realtime-priority", type=int, default=None,
                    help="the node's realtime_priority (default: the node's own, 0)")
    ap.add_argument("--spin-wait-us", type=int, default=0,
                    help="the node's spin_wait_us (spin before each deadline instead of sleeping)")
    ap.add_argument("--cpu-dma-latency-us", type=int, default=None,
                    help="the node's cpu_dma_latency_us (default: the node's own, 0; -1: off); "
                         "the floor is measured under the same request")
    ap.add_argument("--executor", default="single_threaded", choices=EXECUTORS,
                    help="the node's executor parameter")
    ap.add_argument("--compare-executors", action="store_true",
                    help="one run of each executor, then a table of the three")
    ap.add_argument("--rates", default=None,
                    help="comma-separated rates [Hz]: the highest with no state missing and "
                         "lateness p99 under one period")
    ap.add_argument("--soak", type=float, default=None, metavar="SECONDS",
                    help="soak with the shift controller shifting 3->4->3 for this long")
    ap.add_argument("--floor-seconds", type=float, default=None,
                    help="duration of the machine-floor loop (default: a quarter of --seconds)")
    ap.add_argument("-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
                    help="another parameter of the node (repeatable)")
    ap.add_argument("--plant", default=None, metavar="NAME",
                    help="the node's gearbox_config: a gearbox or powertrain, bundled name or "
                         "path (default: the node's, the paper's box)")
    ap.add_argument("--element", default=None,
                    help="the open element the latency probe commands (default F6 on the "
                         "paper's box; with --plant the first element open in the node's "
                         "initial gear: A on the 8HP70 car in 3rd)")
    args = ap.parse_args(argv)
    if args.plant:
        args.param = [f"gearbox_config:={args.plant}", *args.param]
    if args.element is None:
        args.element = probe_element(args.plant, args.param) if args.plant else "F6"
    common = dict(priority=args.realtime_priority, spin_wait_us=args.spin_wait_us,
                  floor_seconds=args.floor_seconds, params=args.param,
                  cpu_latency_us=args.cpu_dma_latency_us, element=args.element)
    if args.soak is not None:
        r = measure(args.executor, args.soak, args.rate_hz, soak=True,
                    **{**common, "floor_seconds": args.floor_seconds or 10.0})
        soak_report(r)
        return 0
    if args.rates:
        best = None
        for rate in (float(x) for x in args.rates.split(",")):
            r = measure(args.executor, args.seconds, rate, **common)
            period_us = 1e6 / rate
            ok = r["missing"] == 0 and r["late_p99"] < period_us
            print(f"{rate:g} Hz: {100.0 * r['states'] / r['wall'] / rate:.2f} % of the rate, "
                  f"{r['missing']} missing, lateness p99 {r['late_p99']:.0f} us "
                  f"(period {period_us:.0f} us; floor p99 {r['floor']['p99'] * 1e6:.0f} us), "
                  f"tick p50 {r['tick_p50']:.0f} us, CPU {r['cpu']:.0f} %: "
                  f"{'ok' if ok else 'too fast'}")
            if ok:
                best = rate
        print(f"highest_rate_hz={best if best is not None else 0:g}")
        return 0
    if args.compare_executors:
        rows = []
        for ex in EXECUTORS:
            r = measure(ex, args.seconds, args.rate_hz, **common)
            report(r)
            rows.append(r)
            print()
        print(f"{'executor':<16} {'rate %':>7} {'missing':>7} {'late p99':>9} {'floor p99':>9} "
              f"{'tick p50':>8} {'CPU %':>6} {'lat p99':>8}   [us, latency ms]")
        for r in rows:
            t = targets(r)
            print(f"{r['executor']:<16} {t['rate_pct'][0]:7.2f} {r['missing']:7d} "
                  f"{r['late_p99']:9.0f} {r['floor']['p99'] * 1e6:9.0f} {r['tick_p50']:8.0f} "
                  f"{r['cpu']:6.0f} {t['latency_ms_p99'][0]:8.2f}")
        return 0
    report(measure(args.executor, args.seconds, args.rate_hz, **common))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    finally:
        import rclpy
        rclpy.try_shutdown()
