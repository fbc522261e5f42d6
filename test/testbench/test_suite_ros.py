"""The test bench against ROS 2 controllers: a black-box node given by ``command:``, a
controller that never starts or ends at once (errors, not failures), the example node in
lockstep run twice (the same values to the last digit), and each case's rosbag2."""
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pgbox_sim.model.validate import ConfigError
from pgbox_sim.recording.bag import read_run
from pgbox_sim.testbench.suite_file import load_suite, suite_from_dict
from pgbox_sim.testbench.suite_run import run_one

TESTS = Path(__file__).resolve().parent
HOLDING_NODE = [sys.executable, str(TESTS / "bench_controllers" / "holding_node.py")]


@pytest.fixture(autouse=True)
def loopback(monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", os.environ.get("ROS_DOMAIN_ID", "71"))


def box_suite(command, expect, **top):
    return suite_from_dict({"name": "ros_box", "plant": "six_speed",
                            "controller": {"command": command},
                            "cases": [{"name": "hold", "initial": {"gear": 3,
                                                                   "input_speed": 150.0},
                                       "duration": 0.5, "expect": expect}], **top})


def test_a_black_box_node_given_by_command_is_judged_and_its_bag_holds_every_state(tmp_path):
    suite = box_suite(HOLDING_NODE, [{"always": "gear", "min": 3, "max": 3},
                                     {"within": 0.3, "gear": 4}])
    result = run_one(suite, suite.cases[0], tmp_path / "bag")
    assert result.status == "failed", result.error
    held, shifted, clean = result.verdicts
    assert held.passed, held.message
    assert clean.passed and clean.message == "no command refused"   # built in
    assert not shifted.passed and "not gear 4 by t = 0.300 s" in shifted.message
    run = read_run(tmp_path / "bag")
    t = run["stream"]["t"]
    assert t.size == 500 and t[0] == pytest.approx(1e-3)
    np.testing.assert_allclose(np.diff(t), 1e-3, atol=1e-9)
    # the node held what the controller sent from the second tick on: 2 MPa on 3rd's elements
    gb = suite.powertrain.gearbox
    closed = sorted(gb.gears[3])
    for i in closed:
        assert run["stream"][f"pressure_command_{gb.clutch_names[i]}"][-1] == pytest.approx(2.0e6)
    assert (tmp_path / "bag_logs" / "controller.log").is_file()


def test_a_node_wired_wrongly_fails_its_case_with_the_refusal_in_the_verdict(tmp_path):
    """A node that names an element Z: gearbox_sim refuses every command, and the case fails
    its built-in {never: command_rejected} naming the reason, the topic, how many and when,
    in the verdict, junit.xml and report.md; allow_rejected_commands lets it pass."""
    from pgbox_sim.testbench.suite_reports import write_junit, write_report
    suite = box_suite(HOLDING_NODE + ["--wrong-name"], [{"always": "gear", "min": 3, "max": 3}])
    result = run_one(suite, suite.cases[0], tmp_path / "bag")
    assert result.status == "failed", result.error
    held, refused = result.verdicts
    assert held.passed and refused.expectation.text == "{never: command_rejected}"
    assert not refused.passed
    assert re.match(r"\d+ commands refused on clutch_pressures, the first at t = 0\.0\d\d s: "
                    r"clutch_pressures.name: unknown clutch 'Z'", refused.message), refused.message
    assert refused.value >= 100   # every answer of the 0.5 s
    write_junit([result], suite, tmp_path / "junit.xml")
    write_report([result], suite, tmp_path)
    for name in ("junit.xml", "report.md"):
        assert "unknown clutch 'Z'" in (tmp_path / name).read_text(), name
    allowed = box_suite(HOLDING_NODE + ["--wrong-name"], [{"always": "gear", "min": 3}],
                        allow_rejected_commands=True)
    assert run_one(allowed, allowed.cases[0], tmp_path / "bag2").status == "passed"


def test_a_controller_that_never_starts_or_ends_at_once_is_an_error_not_a_failure(tmp_path):
    sleeper = [sys.executable, "-c", "import time; time.sleep(600)"]
    suite = box_suite(sleeper, [{"always": "gear", "min": 3}], start_timeout=8.0)
    result = run_one(suite, suite.cases[0], tmp_path / "a")
    assert result.status == "error" and "the controller did not start" in result.error, \
        result.error
    assert "start_timeout" in result.error and not result.verdicts
    quits = [sys.executable, "-c", "import sys; print('no calibration'); sys.exit(3)"]
    suite = box_suite(quits, [{"always": "gear", "min": 3}])
    result = run_one(suite, suite.cases[0], tmp_path / "b")
    assert result.status == "error" and "controller ended with exit status 3" in result.error
    assert "no calibration" in result.error
    suite = box_suite(["/nonexistent/tcu"], [{"always": "gear", "min": 3}])
    result = run_one(suite, suite.cases[0], tmp_path / "c")
    assert result.status == "error" and "/nonexistent/tcu" in result.error


def _count(bag, topic):
    """Messages of the topic ending in `topic` in `bag`."""
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        return sum(c.msgcount for c in reader.connections if c.topic.endswith(topic))


def _stamps(bag, topic):
    """The log times [ns] of the messages of the topic ending in `topic` in `bag`."""
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic.endswith(topic)]
        return [t for _, t, _ in reader.messages(connections=conns)]


def test_the_example_node_in_lockstep_gives_the_same_run_twice_and_the_offline_verdicts(
        tmp_path, monkeypatch):
    """A launch on the car with the example controller as a ROS 2 node: two lockstep runs,
    one with the controller composed with gearbox_sim in one process and ~/step calls that
    span the script's waits, a wait on the car's speed one call that gearbox_sim ends where
    the speed is reached (the defaults), one with the controller as a process of its own and
    every call 10 ticks, give the same bag to the last digit (the step that waited on the
    speed applied at the same state), and the verdicts of the in-process run."""
    from pgbox_sim.control.demo_script import ScriptRunner
    from pgbox_sim.testbench import suite_ros
    case = {"name": "launch", "initial": {"gear": 1, "input_speed": 0.0, "engine_speed": 78.5,
                                          "brake": 1.0},
            "duration": 4.5, "steps": [{"brake": 0.0, "wait": 0.5}, {"pedal": 0.5, "wait": 0.5},
                                       {"pedal": 0.5, "at_vehicle_speed": 1.5}],
            "expect": [{"within": 4.0, "gear": 2}, {"never": "shift_failed"},
                       {"shifts": "1->2", "shift_time": {"max": 0.6}},
                       {"always": "engine_speed", "max": 300.0}]}
    suite = suite_from_dict({"name": "car", "plant": "zf_8hp70_car",
                             "node": {"holding_pressure": 1.6e6},
                             "controller": {"example": "zf_8hp70_car"}, "cases": [case]})
    stops, step = [], suite_ros._Bench.step
    monkeypatch.setattr(suite_ros._Bench, "step", lambda bench, ticks, *args, stop=None:
                        (stops.append(stop), step(bench, ticks, *args, stop=stop))[1])
    runs = [run_one(suite, suite.cases[0], tmp_path / "bag0")]
    assert sorted(p.name for p in (tmp_path / "bag0_logs").iterdir()) == \
        ["gearbox_sim_and_controller.log"]   # one process: the container
    assert [s.conditions for s in stops if s is not None] == [{"at_vehicle_speed": 1.5}]
    suite.compose = False
    monkeypatch.setattr(suite_ros, "QUIET_STEP_TICKS", suite_ros.BENCH_STEP_TICKS)
    monkeypatch.setattr(ScriptRunner, "awaited_step", lambda runner: None)
    runs.append(run_one(suite, suite.cases[0], tmp_path / "bag1"))
    assert sorted(p.name for p in (tmp_path / "bag1_logs").iterdir()) == \
        ["controller.log", "gearbox_sim.log"]
    for r in runs:
        assert r.status == "failed", (r.error, [v.message for v in r.verdicts])
        assert [v.passed for v in r.verdicts] == [True, True, True, False, True]
    bags = [read_run(tmp_path / f"bag{k}") for k in range(2)]
    a, b = (bag["stream"] for bag in bags)
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    # the same shift requests and as many shift events (the last ones taken before the
    # processes are stopped)
    assert bags[0]["requests"] == bags[1]["requests"] and len(bags[0]["requests"]) >= 1
    assert _count(tmp_path / "bag0", "shift_status") == _count(tmp_path / "bag1",
                                                                "shift_status") > 2
    # the bench's driver inputs at the same states: the last, once the car is at 1.5 m/s
    sent = [_stamps(tmp_path / f"bag{k}", "driver_input") for k in range(2)]
    assert sent[0] == sent[1] and len(sent[0]) == 3
    t = a["t"]
    at = int(np.searchsorted(t, sent[0][-1] * 1e-9 - 1e-6))   # the state it follows
    assert a["vehicle_speed"][at] >= 1.5 and round(t[at] * 1e3) % 10 == 0
    assert a["vehicle_speed"][at - 10] < 1.5
    for va, vb in zip(*(r.verdicts for r in runs)):
        assert (va.message, va.value, va.worst) == (vb.message, vb.value, vb.worst) or \
            np.isnan(va.value)
    suite.offline = True
    offline = run_one(suite, suite.cases[0])
    assert [v.passed for v in offline.verdicts] == [True, True, True, False, True]
    # the controller node's handler fed the bag's states (bench_controller_node)
    bench = [sys.executable, "-m", "benchmarks.node.bench_controller_node"]
    proc = subprocess.run([*bench, str(tmp_path / "bag0"), "--states", "1000"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    per_state = re.search(r"handler: ([0-9.]+) us a state \(1000 states", proc.stdout)
    assert per_state and float(per_state.group(1)) > 0.0, proc.stdout
    proc = subprocess.run([*bench, str(tmp_path / "no_bag")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "no_bag" in proc.stderr

    # the drive in the bag replayed as a case: the same inputs at the same times
    replayed = suite_from_dict({"name": "replay", "plant": "zf_8hp70_car", "offline": True,
                                "node": {"holding_pressure": 1.6e6},
                                "controller": {"example": "zf_8hp70_car"},
                                "cases": [{**{k: v for k, v in case.items() if k != "steps"},
                                           "replay": "bag0"}]}, tmp_path)
    steps = replayed.cases[0].steps
    assert [(s.brake, s.pedal) for s in steps] == [(0.0, None), (None, 0.5)]
    replay = run_one(replayed, replayed.cases[0])
    assert [v.passed for v in replay.verdicts] == [True, True, True, False, True]
    assert abs(replay.verdicts[0].time - offline.verdicts[0].time) < 0.02   # 2nd gear reached
    with pytest.raises(ConfigError, match=r"cases\[0\]\.replay: .*not a rosbag2"):
        suite_from_dict({"name": "r", "plant": "zf_8hp70_car", "controller": {"example":
                         "zf_8hp70_car"}, "cases": [{"name": "x", "replay": "nothing_here",
                                                     "expect": [{"never": "flare"}]}]}, tmp_path)


def test_a_fault_step_against_the_ros_node_is_injected_through_its_service(tmp_path):
    """The on-coming element of 3->4 stuck off from a step: against the example controller as
    a ROS 2 node the shift fails as it does offline, and every state after the step names the
    fault in the case's bag."""
    case = {"name": "stuck_D", "initial": {"gear": 3, "engine_speed": 165.0,
                                            "input_speed": 160.7, "output_speed": 76.4},
            "duration": 3.0,
            "steps": [{"pedal": 0.3}, {"fault": {"kind": "pressure_stuck", "target": "D",
                                                 "value": 0.0}, "wait": 0.3},
                      {"gear": 4, "wait": 0.2}],
            "expect": [{"never": "shift_failed"}, {"within": 3.0, "gear": 3}]}
    suite = suite_from_dict({"name": "car", "plant": "zf_8hp70_car",
                             "node": {"holding_pressure": 1.6e6},
                             "controller": {"example": "zf_8hp70_car"}, "cases": [case]})
    ros = run_one(suite, suite.cases[0], tmp_path / "bag")
    suite.offline = True
    offline = run_one(suite, suite.cases[0])
    for r in (ros, offline):
        assert r.status == "failed", r.error
        assert [v.passed for v in r.verdicts] == [False, True, True]
        assert "not locked: D" in r.verdicts[0].message
        assert r.faults and r.faults[0][1] == ["pressure_stuck:D=0"]
    assert abs(ros.faults[0][0] - offline.faults[0][0]) <= 0.011   # the bench's 10-tick steps
    run = read_run(tmp_path / "bag")
    assert run["faults"] == ros.faults


def test_the_example_nodes_fault_code_reaches_the_bench_from_its_diagnostics(tmp_path):
    """A case of the bundled fault suite against the example controller as a ROS 2 node: the
    node reads the sensors topic, sets SPEED_SENSOR, and the bench takes the code, at the
    state's time, from /diagnostics."""
    path = Path(__file__).resolve().parents[2] / "config" / "tests" / "zf_8hp70_car_faults.yaml"
    suite = load_suite(path)
    case = next(c for c in suite.cases if c.name == "output_sensor_dropout_substituted")
    ros = run_one(suite, case, tmp_path / "bag")
    assert ros.status == "passed", (ros.error, [v.message for v in ros.verdicts])
    (t, level, code, message), = ros.diagnostics
    assert (level, code) == ("ERROR", "SPEED_SENSOR") and "output speed sensor" in message
    suite.offline = True
    offline = run_one(suite, case)
    assert offline.diagnostics[0][2] == code and abs(offline.diagnostics[0][0] - t) <= 0.021


def test_the_lockstep_floor_is_measured_between_processes_and_within_one():
    """bench_lockstep's floor: round trips of a message to another Python process and back,
    and between two nodes of one process (each a positive time; the cheaper in one process
    is what composing the controller gains: asserted by docs/measured.md's run, not here)."""
    from benchmarks.testbench import bench_lockstep
    between = bench_lockstep.floor_between_processes(50)
    within = bench_lockstep.floor_in_process(50)
    assert 0.0 < between < 1.0 and 0.0 < within < 1.0, (between, within)
