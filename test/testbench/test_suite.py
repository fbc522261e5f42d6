"""The controller test bench (``pgbox-sim test``): suite files checked field by field, each
kind of expectation passing and failing on records made to do so, cases run against the
example controller and a class of the user's, determinism, JUnit read by junitparser, the
pytest plugin collecting a suite."""
import copy
import math
import subprocess
import sys
from pathlib import Path

import junitparser
import numpy as np
import pytest
import yaml

from pgbox_sim.control.shift_quality import ShiftQuality
from pgbox_sim.model.gearbox_file import load_gearbox
from pgbox_sim.model.validate import ConfigError
from pgbox_sim.testbench.suite_file import load_suite, suite_from_dict
from pgbox_sim.testbench.suite_run import run_one, run_suite
from pgbox_sim.testbench.verdicts import evaluate

ROOT = Path(__file__).resolve().parents[2]
TESTS = Path(__file__).resolve().parent
PY = sys.executable
CAR_CASE = {"name": "launch", "initial": {"gear": 1, "input_speed": 0.0, "engine_speed": 78.5,
                                          "brake": 1.0},
            "duration": 6.0, "steps": [{"brake": 0.0, "wait": 1.0}, {"pedal": 0.4, "wait": 0.5}],
            "expect": [{"always": "engine_speed", "max": 680.0}]}


def car_suite(*cases, **top):
    return copy.deepcopy({"name": "bench_test", "plant": "zf_8hp70_car",
                          "node": {"holding_pressure": 1.6e6}, "offline": True,
                          "controller": {"example": "zf_8hp70_car"},
                          "cases": list(cases) or [CAR_CASE], **top})


def box_suite(*expect, controller="python", duration=0.5):
    return {"name": "box", "plant": "six_speed",
            "controller": {controller: "bench_controllers.holding:HoldGear"},
            "cases": [{"name": "hold", "initial": {"gear": 3, "input_speed": 150.0},
                       "duration": duration, "expect": list(expect)}]}


# ---- the suite file --------------------------------------------------------------------------
@pytest.mark.parametrize("edit, words", [
    (lambda d: d.pop("plant"), ["plant", "None"]),
    (lambda d: d.update(plant="no_such_box"), ["plant", "no_such_box"]),
    (lambda d: d.update(controller={"example": "x", "python": "a:B"}), ["controller"]),
    (lambda d: d.update(controller={"python": "no_colon"}), ["controller.python", "no_colon"]),
    (lambda d: d.update(mode="fast"), ["mode", "fast"]),
    (lambda d: d.update(lockstep_delay_ticks=0), ["lockstep_delay_ticks", "0"]),
    (lambda d: d.update(compose="yes"), ["compose", "yes"]),
    (lambda d: d["cases"][0].update(duration=-1.0), ["cases[0].duration", "-1"]),
    (lambda d: d["cases"][0].update(surprise=1), ["cases[0]", "surprise"]),
    (lambda d: d["cases"][0]["initial"].update(gear=12), ["cases[0].initial.gear", "12"]),
    (lambda d: d["cases"][0]["steps"].append({"pedal": 0.2, "brake": 0.1}), ["cases[0].steps[2]"]),
    (lambda d: d["cases"][0]["expect"].append({"always": "engine_speed"}),
     ["cases[0].expect[1]", "min and/or max"]),
    (lambda d: d["cases"][0]["expect"].append({"never": "shift_exploded"}),
     ["cases[0].expect[1].never", "shift_exploded", "tie_up"]),
    (lambda d: d["cases"][0]["expect"].append({"within": 2.0, "gear": 11}),
     ["cases[0].expect[1].gear", "11"]),
    (lambda d: d["cases"][0]["expect"].append({"within": 2.0, "after_step": 5, "gear": 2}),
     ["cases[0].expect[1].after_step", "5"]),
    (lambda d: d["cases"][0]["expect"].append({"shifts": "sideways", "shift_time": {"max": 1}}),
     ["cases[0].expect[1].shifts", "sideways"]),
    (lambda d: d["cases"][0]["expect"].append({"shifts": "all", "smoothness": {"max": 1}}),
     ["cases[0].expect[1].smoothness"]),
    (lambda d: d["cases"][0]["expect"].append({"always": "engine_speed", "min": 9.0, "max": 1.0}),
     ["cases[0].expect[1]", "min 9", "max 1"]),
    (lambda d: d["cases"].append(dict(d["cases"][0])), ["cases[1].name", "launch"]),
    (lambda d: d["cases"][0]["steps"].append({"fault": {"kind": "pressure_stuck", "target": "F9",
                                                        "value": 0.0}}),
     ["cases[0].steps[2].fault.target", "F9"]),
    (lambda d: d["cases"][0]["steps"].append({"fault": "stuck"}), ["cases[0].steps[2].fault"]),
    (lambda d: d["cases"][0]["steps"].append({"clear_faults": "yes"}),
     ["cases[0].steps[2].clear_faults", "yes"]),
    (lambda d: d.update(controller_params={"anti_shufle_gain": 5.0}),
     ["controller_params.anti_shufle_gain", "not a parameter"]),
    (lambda d: d.update(controller_params={"anti_shuffle_gain": "high"}),
     ["controller_params.anti_shuffle_gain", "high"]),
    (lambda d: d.update(controller={"python": "a:B"}, controller_params={"fill_time": 0.1}),
     ["controller_params", "python"]),
    (lambda d: d["cases"][0]["expect"].append({"shifts": "all", "shuffle_amplitude": {"max": "x"}}),
     ["cases[0].expect[1].shuffle_amplitude"]),
    # typos in names, caught when the suite is read, with the nearest known names
    (lambda d: d["cases"][0]["expect"].append({"always": "engine_sped", "max": 680.0}),
     ["cases[0].expect[1].always", "'engine_sped' is not a state field", "nearest: engine_speed"]),
    (lambda d: d["cases"][0]["expect"].append({"never": "vehicle_sped", "max": 80.0}),
     ["cases[0].expect[1].never", "'vehicle_sped'", "nearest: vehicle_speed"]),
    (lambda d: d["cases"][0]["expect"].append({"within": 6.0, "gaer": 2}),
     ["cases[0].expect[1].gaer: not a key of within", "nearest: gear"]),
    (lambda d: d["cases"][0]["expect"].append({"within": 6.0, "vehicle_sped": {"min": 1.0}}),
     ["cases[0].expect[1].vehicle_sped", "nearest: vehicle_speed"]),
    (lambda d: d["cases"][0]["expect"].append({"always": "engine_speed", "maxx": 600.0}),
     ["cases[0].expect[1].maxx: not a key", "nearest: max"]),
    (lambda d: d["cases"][0]["expect"].append({"shifts": "all", "shift_tme": {"max": 1.0}}),
     ["cases[0].expect[1].shift_tme: not a key of shifts", "nearest: shift_time"]),
    (lambda d: d["cases"][0]["expect"].append({"never": "shift_faild"}),
     ["cases[0].expect[1].never", "nearest: shift_failed"]),
    (lambda d: d["cases"][0]["expect"].append({"always": "clutch_slip.Z", "max": 1.0}),
     ["cases[0].expect[1].always", "'clutch_slip.Z'"]),
])
def test_bad_suites_name_the_field_and_the_value(edit, words):
    data = yaml.safe_load(yaml.safe_dump(car_suite()))
    edit(data)
    with pytest.raises(ConfigError) as err:
        suite_from_dict(data)
    assert all(w in str(err.value) for w in words), str(err.value)


def test_a_misspelled_field_exits_2_before_any_case_runs(tmp_path):
    """``{always: engine_sped}`` is a bad file (exit 2, one line naming the field and the
    nearest names, its place said once), not a failed case after the run."""
    data = car_suite()
    data["cases"][0]["expect"].append({"always": "engine_sped", "max": 680.0})
    path = tmp_path / "typo.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.run([PY, "-m", "pgbox_sim.cli.main", "test", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = (proc.stdout + proc.stderr).strip().splitlines()
    assert len(lines) == 1 and "engine_sped" in lines[0] and "nearest: engine_speed" in lines[0]
    assert lines[0].count("cases[0].expect[1]") == 1, lines[0]
    assert not (tmp_path / "out" / "junit.xml").exists()   # nothing ran


def test_a_bad_suite_file_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    data = car_suite()
    data["cases"][0]["expect"] = [{"within": -1.0, "gear": 2}]
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.run([PY, "-m", "pgbox_sim.cli.main", "test", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cases[0].expect[0].within" in lines[0] and "-1" in lines[0]


# ---- faults in test cases ---------------------------------------------------------------------
# 8 m/s in 3rd: inside the schedule's band at 30 % pedal (3->4 at 11 m/s, 3->2 below 4.4)
IN_THIRD = {"gear": 3, "engine_speed": 165.0, "input_speed": 160.7, "output_speed": 76.4}


def _fault_case(name, fault, expect, after=(), duration=4.0):
    return {"name": name, "initial": IN_THIRD, "duration": duration,
            "steps": [{"pedal": 0.3}, {"fault": fault, "wait": 0.3} if fault else
                      {"pedal": 0.3, "wait": 0.3},
                      {"gear": 4, "wait": 0.2}, *after],
            "expect": expect}


def test_fault_steps_break_what_they_must_and_clearing_heals_the_plant():
    # the controller without its diagnosis: the plant's side alone (a diagnosing controller
    # keeps D out of use after the failed shifts, cleared plant or not)
    stuck = {"kind": "pressure_stuck", "target": "D", "value": 0.0}
    suite = suite_from_dict(car_suite(controller={"example": "zf_8hp70_car_no_diagnosis"}, *(
        _fault_case("stuck_on_coming", stuck, [{"never": "shift_failed"}]),
        _fault_case("cleared", stuck, [{"within": 2.0, "after_step": 3, "gear": 4}],
                    after=[{"clear_faults": True, "wait": 2.6}, {"gear": 4, "wait": 0.2}],
                    duration=8.0),
        _fault_case("pressures_lost", {"kind": "commands_lost", "target": "clutch_pressures"},
                    [{"within": 3.0, "gear": 4}]),
        _fault_case("pressures_late", {"kind": "commands_delayed",
                                       "target": ["clutch_pressures"], "value": 0.05},
                    [{"within": 3.0, "gear": 4}]),
        _fault_case("healthy", None, [{"within": 3.0, "gear": 4}]))))
    results = {c.name: run_one(suite, c) for c in suite.cases}
    failed = results["stuck_on_coming"].verdicts[0]
    assert not failed.passed and "not locked: D" in failed.message
    assert results["stuck_on_coming"].faults[0][1] == ["pressure_stuck:D=0"]
    assert results["cleared"].verdicts[0].passed, results["cleared"].verdicts[0].message
    assert results["cleared"].faults[-1][1] == []          # cleared: named no more
    # every reply lost: the box holds 3rd whatever the controller commands
    assert not results["pressures_lost"].verdicts[0].passed
    assert set(np.unique(results["pressures_lost"].plot["gear"])) <= {3.0}
    # 50 ms late: the shift still completes, later than the healthy one by about that
    def in_fourth(result):
        return result.plot["t"][np.argmax(result.plot["gear"] == 4.0)]
    late = results["pressures_late"]
    assert late.verdicts[0].passed, late.verdicts[0].message
    assert in_fourth(late) - in_fourth(results["healthy"]) == pytest.approx(0.05, abs=0.01)


# ---- verdicts on records made to pass and to fail --------------------------------------------
@pytest.fixture(scope="module")
def box():
    return load_gearbox("six_speed")


def record(box, **columns):
    t = np.arange(0.0, 2.0 + 1e-9, 1e-3)
    rec = {"t": t, "gear": np.full(t.size, 3.0), "phase": ["idle"] * t.size, "events": [],
           "step_times": [0.5], "shifts": [], "gearbox": box}
    for name, f in columns.items():
        rec[name] = f(t)
    return rec


def verdict(box, rec, spec, n_steps=1):
    data = box_suite(spec)
    data["cases"][0]["steps"] = [{"load_torque": 100.0}] * n_steps
    exp = suite_from_dict(data).cases[0].expect[0]
    return evaluate(exp, rec, box)


def test_always_passes_within_its_limits_and_fails_at_the_first_violation(box):
    rec = record(box, engine_speed=lambda t: 100.0 + 50.0 * t)   # 100 .. 200 rad/s
    assert verdict(box, rec, {"always": "engine_speed", "max": 250.0}).passed
    v = verdict(box, rec, {"always": "engine_speed", "max": 150.0})
    assert not v.passed and v.time == pytest.approx(1.001) and v.worst == pytest.approx(200.0)
    assert v.value == pytest.approx(150.05) and v.gear == 3 and v.phase == "idle"
    # a window: only 0.2 .. 0.8 s is looked at
    assert verdict(box, rec, {"always": "engine_speed", "max": 150.0, "from": 0.2,
                              "to": 0.8}).passed
    v = verdict(box, rec, {"always": "engine_speed", "min": 130.0, "from": 0.2, "to": 0.8})
    assert not v.passed and v.time == pytest.approx(0.2) and v.worst == pytest.approx(110.0)


def test_an_array_field_by_element_name_and_a_field_the_state_lacks(box):
    rec = record(box, slip_F3=lambda t: np.where(t > 1.5, 40.0, 0.0))
    v = verdict(box, rec, {"always": "clutch_slip.F3", "max": 10.0})
    assert not v.passed and v.time == pytest.approx(1.501)
    with pytest.raises(ConfigError, match=r"always: 'clutch_slip.F9' is not a state field of "
                                          r"six_speed \(nearest: clutch_slip.F\d"):
        verdict(box, rec, {"always": "clutch_slip.F9", "max": 10.0})   # caught when read
    v = verdict(box, rec, {"always": "fill_F3", "max": 1.0})   # a field this record lacks
    assert not v.passed and "cases[0].expect[0]" not in v.message, v.message   # said beside it
    assert "'fill_F3' is not a field" in v.message


def test_never_a_range_and_never_a_named_condition(box):
    rec = record(box, vehicle_acceleration=lambda t: np.sin(2 * np.pi * t))
    assert verdict(box, rec, {"never": "vehicle_acceleration", "min": 1.5}).passed
    v = verdict(box, rec, {"never": "vehicle_acceleration", "min": 0.99})
    assert not v.passed and v.time == pytest.approx(np.arcsin(0.99) / (2 * np.pi), abs=1e-3)
    rec["events"] = [(0.7, "accepted", 3, 4, ""), (1.2, "failed", 3, 4, "on-coming did not lock")]
    v = verdict(box, rec, {"never": "shift_failed"})
    assert not v.passed and v.time == 1.2 and "on-coming did not lock" in v.message
    assert verdict(box, rec, {"never": "shift_refused"}).passed
    assert verdict(box, rec, {"never": "shift_failed", "to": 1.0}).passed   # before it


def test_within_from_the_start_and_after_a_step(box):
    rec = record(box)
    rec["gear"] = np.where(rec["t"] >= 1.2, 4.0, 3.0)
    assert verdict(box, rec, {"within": 1.5, "gear": 4}).passed
    v = verdict(box, rec, {"within": 1.0, "gear": 4})
    assert not v.passed and v.time == pytest.approx(1.0)
    # after step 0, applied at 0.5 s: 4th must come by 0.5 + T
    assert verdict(box, rec, {"within": 0.75, "after_step": 0, "gear": 4}).passed
    assert not verdict(box, rec, {"within": 0.65, "after_step": 0, "gear": 4}).passed
    rec["vehicle_speed"] = rec["t"] * 2.0
    assert verdict(box, rec, {"within": 0.6, "after_step": 0, "vehicle_speed": {"min": 2.0}}).passed
    rec["step_times"] = [None]
    v = verdict(box, rec, {"within": 5.0, "after_step": 0, "gear": 4})
    assert not v.passed and "never applied" in v.message


def test_within_a_named_condition_occurs_after_a_step(box):
    """A refusal the case asks for: at least once in the window, counted from the tick before
    the step (the controller answers with the newest state it has)."""
    rec = record(box)
    rec["events"] = [(0.499, "refused", 3, -1, "stop first"), (1.4, "failed", 3, 4, "")]
    v = verdict(box, rec, {"within": 0.1, "after_step": 0, "occurs": "shift_refused"})
    assert v.passed and v.time == 0.499 and "stop first" in v.message
    v = verdict(box, rec, {"within": 0.5, "after_step": 0, "occurs": "shift_failed"})
    assert not v.passed and "no shift_failed by t = 1.000 s" in v.message
    assert verdict(box, rec, {"within": 1.5, "occurs": "shift_failed"}).passed
    with pytest.raises(ConfigError, match=r"expect\[0\]\.occurs: 'stall'"):
        verdict(box, rec, {"within": 1.0, "occurs": "stall"})


def test_shift_metrics_by_selector(box):
    rec = record(box)
    rec["shifts"] = [ShiftQuality(3, 4, 0.5, 0.4, {"F1": 900.0}, jerk_peak=100.0),
                     ShiftQuality(4, 3, 1.5, 0.7, {"F2": 300.0}, jerk_peak=500.0)]
    assert verdict(box, rec, {"shifts": "upshifts", "shift_time": {"max": 0.5}}).passed
    v = verdict(box, rec, {"shifts": "all", "shift_time": {"max": 0.5}})
    assert not v.passed and v.time == 1.5 and "4->3" in v.message and v.worst == 0.7
    assert verdict(box, rec, {"shifts": "3->4", "energy_F1": {"max": 1000.0}}).passed
    assert not verdict(box, rec, {"shifts": "all", "energy_total": {"max": 800.0}}).passed
    v = verdict(box, rec, {"shifts": "5->6", "shift_time": {"max": 1.0}})
    assert not v.passed and "no shift" in v.message


def test_flare_and_tie_up_from_the_synchronous_speeds_and_the_output_torque(box):
    """A 3->4 upshift at w_out = 50 rad/s: the input runs at r3*w_out, flares 20 rad/s above
    it (flare); then a second run where the output torque falls to a quarter of the new
    gear's level (tie-up)."""
    r3, r4 = box.ratio(3), box.ratio(4)
    i_in, i_out = box.input_index + 1, box.output_index + 1
    n = len(box.inertia_names)

    def shift_record(w_in, load):
        rec = record(box, **{f"omega_{k + 1}": (lambda t: np.zeros(t.size)) for k in range(n)})
        t = rec["t"]
        rec[f"omega_{i_out}"] = np.full(t.size, 50.0)
        rec[f"omega_{i_in}"] = w_in(t)
        rec["load_torque"] = load(t)
        rec["shifts"] = [ShiftQuality(3, 4, 0.5, 0.5, {})]
        return rec
    sync = lambda t: np.where(t < 0.7, r3, r4) * 50.0   # noqa: E731
    rec = shift_record(lambda t: sync(t) + np.where((t > 0.6) & (t < 0.65), 20.0, 0.0),
                       lambda t: np.full(t.size, 400.0))
    v = verdict(box, rec, {"never": "flare"})
    assert not v.passed and v.time == pytest.approx(0.601) and v.value == pytest.approx(20.0)
    rec = shift_record(sync, lambda t: np.where((t > 0.55) & (t < 0.6), 100.0, 400.0))
    assert verdict(box, rec, {"never": "flare"}).passed
    v = verdict(box, rec, {"never": "tie_up"})
    level = 400.0 * r4 / r3
    assert not v.passed and v.value == pytest.approx((level - 100.0) / level)
    rec = shift_record(sync, lambda t: np.full(t.size, 400.0))
    assert verdict(box, rec, {"never": "tie_up"}).passed
    # the torque hole of a shift that flared is the flare's, not a tie-up
    rec = shift_record(lambda t: sync(t) + np.where((t > 0.6) & (t < 0.65), 20.0, 0.0),
                       lambda t: np.where((t > 0.55) & (t < 0.6), 100.0, 400.0))
    assert not verdict(box, rec, {"never": "flare"}).passed
    assert verdict(box, rec, {"never": "tie_up"}).passed
    # the drive pushes (T_out = 400 N*m before the request): a power-on shift
    assert verdict(box, rec, {"shifts": "power_on", "shift_time": {"max": 1.0}}).passed
    assert "no shift" in verdict(box, rec, {"shifts": "power_off",
                                            "shift_time": {"max": 1.0}}).message


# ---- runs ------------------------------------------------------------------------------------
@pytest.fixture
def tests_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(TESTS))


def test_a_class_of_the_users_runs_offline_and_one_that_cannot_start_is_an_error(tests_on_path):
    suite = suite_from_dict(box_suite({"always": "gear", "min": 3.0, "max": 3.0},
                                      {"within": 0.3, "gear": 4}))
    r = run_one(suite, suite.cases[0])
    assert r.status == "failed" and [v.passed for v in r.verdicts] == [True, False, True]
    assert r.verdicts[-1].expectation.text == "{never: command_rejected}"   # built in
    assert r.sim_s == pytest.approx(0.5)
    data = box_suite({"always": "gear", "min": 3.0})
    data["controller"]["python"] = "bench_controllers.holding:NeverStarts"
    suite = suite_from_dict(data)
    r = run_one(suite, suite.cases[0])
    assert r.status == "error" and "calibration file not found" in r.error and not r.verdicts


def test_the_example_controller_launches_the_car_and_a_rerun_gives_the_same_values():
    case = dict(CAR_CASE, expect=[{"within": 5.0, "gear": 2},
                                  {"within": 1.5, "after_step": 1, "vehicle_speed": {"min": 1.0}},
                                  {"shifts": "1->2", "shift_time": {"max": 0.6}},
                                  {"never": "shift_failed"}, {"never": "flare"},
                                  {"never": "tie_up"},
                                  {"always": "engine_speed", "max": 250.0}])
    suite = suite_from_dict(car_suite(case))
    first, second = (run_one(suite, suite.cases[0]) for _ in range(2))
    assert [v.passed for v in first.verdicts] == [True] * 6 + [False, True], \
        [v.message for v in first.verdicts]
    for a, b in zip(first.verdicts, second.verdicts):   # to the last digit
        assert (a.passed, a.message, a.time, a.value, a.worst) == \
            (b.passed, b.message, b.time, b.value, b.worst) or math.isnan(a.time)
    assert np.array_equal(first.plot["engine_speed"], second.plot["engine_speed"])


def test_the_cli_writes_junit_that_junitparser_reads_and_a_report(tmp_path):
    from junitparser import Error, Failure, JUnitXml
    passing = dict(CAR_CASE, name="passes", requirement="TCU-REQ-001")
    failing = dict(CAR_CASE, name="fails", expect=[{"always": "engine_speed", "max": 150.0}])
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump(car_suite(passing, failing)))
    out = tmp_path / "out"
    proc = subprocess.run([PY, "-m", "pgbox_sim.cli.main", "test", str(path), "--out", str(out),
                           "--jobs", "2"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "1 passed, 1 failed, 0 errors" in proc.stdout
    xml = JUnitXml.fromfile(str(out / "junit.xml"))
    suites = list(xml) if hasattr(xml, "__iter__") else [xml]
    cases = {c.name: c for s in suites for c in s}
    assert set(cases) == {"passes", "fails"}
    assert cases["passes"].is_passed and not cases["fails"].is_passed
    failure = [r for r in cases["fails"].result if isinstance(r, Failure)][0]
    assert "cases[1].expect[0]" in failure.message and "engine_speed" in failure.message
    assert not [r for r in cases["passes"].result if isinstance(r, (Failure, Error))]
    report = (out / "report.md").read_text()
    assert "1 passed, 1 failed, 0 errors of 2 cases" in report and "TCU-REQ-001" in report
    assert (out / "fails.png").stat().st_size > 5000


def test_the_pytest_plugin_collects_each_case_as_a_test(tmp_path):
    passing = dict(CAR_CASE, name="passes")
    failing = dict(CAR_CASE, name="fails", expect=[{"always": "engine_speed", "max": 150.0}])
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump(car_suite(passing, failing)))
    (tmp_path / "scenario.yaml").write_text("gearbox: six_speed\n")   # not a suite: ignored
    proc = subprocess.run([PY, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path),
                           f"--junitxml={tmp_path / 'pytest.xml'}"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout[-3000:]
    assert "1 failed, 1 passed" in proc.stdout and "suite.yaml::fails" in proc.stdout
    assert "cases[1].expect[0] {always: engine_speed, max: 150}" in proc.stdout
    from junitparser import JUnitXml
    names = {c.name for s in JUnitXml.fromfile(str(tmp_path / "pytest.xml")) for c in s}
    assert names == {"passes", "fails"}
    # the bundled suite, its example controller in process (--pgbox-offline): no ROS started
    proc = subprocess.run([PY, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(ROOT / "config" / "tests" / "zf_8hp70_car.yaml"),
                           "--pgbox-offline", "-k", "garage_D_to_R or reverse_refused"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0 and "2 passed, 13 deselected" in proc.stdout, proc.stdout[-2000:]


def test_the_pytest_plugin_writes_the_reports_and_bags_with_pgbox_out(tmp_path):
    """pytest SUITE.yaml --pgbox-out DIR: DIR/<suite>/report.md with a PNG a case and
    junit.xml (offline), and in a ROS run each case's bag."""
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump(car_suite(dict(CAR_CASE, name="passes", duration=2.0))))
    proc = subprocess.run([PY, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(path),
                           "--pgbox-out", str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:]
    out = tmp_path / "out" / "bench_test"
    assert (out / "passes.png").stat().st_size > 10_000
    assert "passes" in (out / "report.md").read_text() and (out / "junit.xml").is_file()
    holding = TESTS / "bench_controllers" / "holding_node.py"
    ros = {"name": "ros_box", "plant": "six_speed", "controller": {"command": [PY, str(holding)]},
           "cases": [{"name": "hold", "initial": {"gear": 3, "input_speed": 150.0},
                      "duration": 0.3, "expect": [{"always": "gear", "min": 3, "max": 3}]}]}
    (tmp_path / "ros.yaml").write_text(yaml.safe_dump(ros))
    proc = subprocess.run([PY, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(tmp_path / "ros.yaml"), "--pgbox-out", str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert list((tmp_path / "out" / "ros_box" / "bags" / "hold").glob("*.mcap"))


def test_the_case_plot_holds_the_gear_through_a_shift_and_shades_the_faults(tmp_path):
    """The gear line never reads 0 inside a shift (1->2 holds A and B, neutral's set, for a
    moment), holds the old gear until the new one locks, and keeps a real neutral; a fault's
    window and a shift's band come from the record."""
    from pgbox_sim.testbench.suite_reports import (display_gear, fault_windows, plot_case,
                                                   plot_data, shift_bands)
    from pgbox_sim.testbench.suite_run import CaseResult
    t = np.arange(0.0, 6.0, 0.1)
    gear = np.where(t < 1.0, 1.0, np.where(t < 1.3, 0.0, np.where(t < 1.5, np.nan, 2.0)))
    gear[t >= 4.0] = 0.0   # a real neutral: the case ends in it
    shown = display_gear(t, gear)
    assert set(shown[t < 1.5]) == {1.0} and set(shown[(t >= 1.5) & (t < 4.0)]) == {2.0}
    assert set(shown[t >= 4.0]) == {0.0}
    assert fault_windows([(2.0, ["pressure_stuck:E=0"]), (3.5, [])], 6.0) == \
        [(2.0, 3.5, "pressure_stuck:E=0")]
    assert fault_windows([(5.0, ["sensor_lost:turbine"])], 6.0) == [(5.0, 6.0, "sensor_lost:turbine")]
    assert shift_bands([(0.9, "accepted"), (1.5, "done"), (3.0, "accepted")], 6.0) == \
        [(0.9, 1.5), (3.0, 6.0)]
    record = {"t": t, "gear": gear, "engine_speed": 100 + t, "vehicle_speed": t,
              "vehicle_acceleration": np.ones_like(t), "pressure_A": 1e6 + 0 * t,
              "pressure_command_A": 1e6 + 0 * t, "slip_A": 0 * t,
              "events": [(0.9, "accepted", 1, 2, ""), (1.5, "done", 1, 2, "")],
              "faults": [(2.0, ["pressure_stuck:E=0"]), (3.5, [])]}
    data = plot_data(record)
    assert {"pressure_A", "pressure_command_A", "slip_A"} <= set(data)
    case = type("Case", (), {"name": "drawn"})()
    plot_case(CaseResult(case, "passed", plot=data), tmp_path / "drawn.png")
    assert (tmp_path / "drawn.png").stat().st_size > 10_000


# ---- the bundled release suite ---------------------------------------------------------------
BUNDLED = ROOT / "config" / "tests" / "zf_8hp70_car.yaml"


def test_the_bundled_release_suite_passes_against_the_example_controller(tmp_path):
    suite = load_suite(BUNDLED)
    assert len(suite.cases) >= 15 and suite.controller == ("example", "zf_8hp70_car")
    words = " ".join(c.name for c in suite.cases)
    for what in ("launch", "kick_down", "tip_in", "tip_out", "coast_down", "hill_start",
                 "N_to_D", "N_to_R", "D_to_R", "reverse_refused"):
        assert what in words, what
    suite.offline = True   # the example controller in process (as a ROS node: measured.md)
    results = run_suite(suite, jobs=2)
    assert [(r.case.name, r.status) for r in results] == \
        [(c.name, "passed") for c in suite.cases], \
        [(r.case.name, r.error, [v.message for v in r.failed_expectations])
         for r in results if r.status != "passed"]
    # a healthy plant: no fault code set, in no case (no false alarm of the diagnosis)
    assert [(r.case.name, r.diagnostics) for r in results if r.diagnostics] == []
    # every kind of expectation is in it, and the named conditions a release test watches
    kinds = {e.kind for c in suite.cases for e in c.expect}
    named = {e.spec.get("never") or e.spec.get("occurs") for c in suite.cases for e in c.expect}
    assert kinds == {"always", "never", "within", "shifts"}
    assert {"shift_failed", "shift_refused", "flare", "tie_up"} <= named


def test_the_miscalibrated_set_fails_the_cases_that_watch_what_it_breaks(tmp_path):
    """The fill too short: the brisk and the full-load launch flare in their 1->2 and the
    brisk launch ties up in its 4->5; a garage shift (no torque phase) still passes. Through
    the CLI's --controller, as a user runs the next calibration against the same cases."""
    proc = subprocess.run(
        [PY, "-m", "pgbox_sim.cli.main", "test", str(BUNDLED), "--out", str(tmp_path),
         "--controller", "{example: zf_8hp70_car_miscalibrated}", "--jobs", "2", "--offline",
         "--case", "launch_50_pct", "--case", "launch_full_load_1_to_7",
         "--case", "garage_N_to_D"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    suites = junitparser.JUnitXml.fromfile(str(tmp_path / "junit.xml"))
    failed = {}
    for ts in suites:
        for tc in ts:
            failed[tc.name] = " ".join(r.message or "" for r in tc.result
                                       if isinstance(r, junitparser.Failure))
    assert set(failed) == {"launch_50_pct", "launch_full_load_1_to_7", "garage_N_to_D"}
    assert "never: flare" in failed["launch_50_pct"] and "never: tie_up" in failed["launch_50_pct"]
    assert "never: flare" in failed["launch_full_load_1_to_7"]
    assert failed["garage_N_to_D"] == ""


# ---- the bundled fault suite -----------------------------------------------------------------
FAULTS = ROOT / "config" / "tests" / "zf_8hp70_car_faults.yaml"


def test_the_fault_suite_passes_and_fails_with_the_diagnosis_switched_off():
    """Each fault class at least once, each case expecting the example controller's reaction;
    the same cases against the same calibration without its diagnosis fail where they expect
    one: the faults are real, and the diagnosis is what passes them."""
    suite = load_suite(FAULTS)
    assert len(suite.cases) >= 10
    kinds = {s.fault.kind for c in suite.cases for s in c.steps if s.fault is not None}
    for family in (("pressure_stuck", "fill_slow"), ("capacity_loss",),
                   ("tcc_stuck_open", "tcc_stuck_closed"), ("sensor_dropout", "sensor_frozen",
                                                            "sensor_offset"),
                   ("torque_reduction_ignored",), ("commands_lost", "commands_delayed")):
        assert set(family) <= kinds, family
    suite.offline = True
    results = run_suite(suite, jobs=2)
    assert [r.status for r in results] == ["passed"] * len(suite.cases), \
        [(r.case.name, r.error, [v.message for v in r.failed_expectations])
         for r in results if r.status != "passed"]
    codes = {d[2] for r in results for d in r.diagnostics}
    # (and the clutch protection, where a fault makes plates slip long: worn plates heat)
    assert codes - {"CLUTCH_HOT", "CLUTCH_PROTECTION"} == {
        "GEAR_RATIO", "SHIFT_INCOMPLETE", "SPEED_SENSOR", "TCC_SLIP", "TORQUE_REDUCTION"}
    off = load_suite(FAULTS, {"example": "zf_8hp70_car_no_diagnosis"})
    off.offline = True
    results = run_suite(off, jobs=2)
    expects_one = {c.name for c in suite.cases if any("diagnostic" in e.spec for e in c.expect)}
    failed = {r.case.name for r in results if r.status == "failed"}
    assert len(expects_one) >= 8 and failed == expects_one, (failed, expects_one)
    assert all(not r.diagnostics for r in results)


THERMAL = ROOT / "config" / "tests" / "zf_8hp70_car_thermal.yaml"


def test_the_thermal_suite_passes_and_its_temperature_calibration_is_what_passes_it():
    """Cold starts, a hot drive and hot launches on a grade pass against the example
    controller; the same calibration without its temperature parameters jerks at -30 degC (its
    fills still running at the torque phase), not at -20 degC; the plates' and
    the oil's temperatures are in the record (the suite's own expectations on them pass)."""
    suite = load_suite(THERMAL)
    suite.offline = True
    results = {r.case.name: r for r in run_suite(suite, jobs=2)}
    assert {n: r.status for n, r in results.items()} == dict.fromkeys(results, "passed"), \
        [(n, [v.message for v in r.failed_expectations]) for n, r in results.items()]
    hot = results["grade_launches_15_pct"]
    codes = [d for d in hot.diagnostics if d[2] == "CLUTCH_PROTECTION"]
    assert codes and all(d[1] == "ERROR" for d in codes)
    assert any(d[2] == "CLUTCH_HOT" and d[1] == "WARN" for d in hot.diagnostics)
    assert not any(d[2].startswith("CLUTCH") for n, r in results.items() if n != hot.case.name
                   for d in r.diagnostics)
    bare = load_suite(THERMAL, {"example": "zf_8hp70_car_no_diagnosis"})
    bare.offline = True
    # (the protection of a calibration without thresholds never acts: not run again here)
    bare.cases = [c for c in bare.cases if c.name.startswith("cold_start")]
    failed = {r.case.name: [v.expectation.spec for v in r.failed_expectations]
              for r in run_suite(bare, jobs=2) if r.status == "failed"}
    assert set(failed) == {"cold_start_minus_30"}, failed
    assert all("jerk_peak" in spec for spec in failed["cold_start_minus_30"])


def test_a_parameter_file_read_once_is_read_anew_when_it_changes(tmp_path):
    """The example controller's parameter files are read once a process (every case asks),
    again when one is edited, and each case gets a copy of its own."""
    from pgbox_sim.testbench.suite_offline import _parameters
    path = tmp_path / "shift_controller.yaml"
    path.write_text("/**/shift_controller:\n  ros__parameters:\n    fill_time: 0.1\n"
                    "    shift_schedule: [1, 2]\n")
    first = _parameters(path)
    assert first == {"fill_time": 0.1, "shift_schedule": [1, 2]}
    first["shift_schedule"].append(3)   # a caller's change stays its own
    assert _parameters(path) == {"fill_time": 0.1, "shift_schedule": [1, 2]}
    path.write_text("/**/shift_controller:\n  ros__parameters:\n    fill_time: 0.25\n")
    assert _parameters(path) == {"fill_time": 0.25}


def test_a_commands_python_is_the_benchs_and_its_script_is_found_beside_the_suite(tmp_path,
                                                                                   monkeypatch):
    """``command: [python, my_tcu_node.py]``: the interpreter is the bench's (the venv's, its
    rclpy and pgbox_msgs), the script the one beside the suite file, from any directory; a
    word that names no file there, and a program on PATH, are left as they are."""
    from pgbox_sim.testbench.suite_ros import _command_line
    (tmp_path / "suites").mkdir()
    (tmp_path / "suites" / "my_tcu_node.py").write_text("")
    suite = tmp_path / "suites" / "my_suite.yaml"
    monkeypatch.chdir(tmp_path)
    assert _command_line(["python", "my_tcu_node.py", "--mode", "sport"], suite) == \
        [sys.executable, str(tmp_path / "suites" / "my_tcu_node.py"), "--mode", "sport"]
    assert _command_line(["python3", "-m", "my_pkg.node"], suite) == \
        [sys.executable, "-m", "my_pkg.node"]
    assert _command_line(["my_tcu", "python", "other.py"], suite) == \
        ["my_tcu", "python", "other.py"]
    assert _command_line(["python", "my_tcu_node.py"], "") == [sys.executable, "my_tcu_node.py"]
