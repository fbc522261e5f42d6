"""pgbox-sim sweep and sweep-report: designs, Dask against serial, resume, failures, Parquet,
bad files, a user's controller class."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from pgbox_sim.sweeps.sweep_file import load_sweep, sweep_from_dict
from pgbox_sim.sweeps.sweep_run import run_sweep

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "pgbox_sim.cli.main"]
METRICS = ["shift_time", "torque_dev_peak", "torque_dev_rms", "jerk_peak", "flare",
           "energy_total"]


def _sweep(**over):
    data = {"name": "t", "gearbox": "six_speed",
            "case": {"shift": "3->4", "request_time": 0.05, "input_speed": 150.0,
                     "load_torque": 1500.0, "duration": 1.0},
            "factors": {"design": "full_factorial", "variables": {
                "gearbox.friction.mu_static": [0.13, 0.16],
                "controller.torque_phase_pressure": [3.0e5, 4.0e5]}},
            "limits": {"shift_time": {"max": 0.33}}}
    for key, value in over.items():
        data[key] = value
    return data


def _write(tmp_path, data, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _run_cli(*args, timeout=300):
    return subprocess.run([*CLI, *map(str, args)], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def test_full_factorial_and_latin_hypercube_designs():
    sweep = sweep_from_dict(_sweep())
    assert sorted(map(tuple, (c.values() for c in sweep.cases()))) == \
        [(0.13, 3e5), (0.13, 4e5), (0.16, 3e5), (0.16, 4e5)]
    lhs = sweep_from_dict(_sweep(factors={"design": "latin_hypercube", "samples": 10, "seed": 3,
                                          "variables": {"gearbox.friction.mu_static":
                                                        {"low": 0.10, "high": 0.20}}}))
    mu = np.array([c["gearbox.friction.mu_static"] for c in lhs.cases()])
    # one sample in each tenth of the range
    assert sorted(np.floor((mu - 0.10) / 0.01).astype(int)) == list(range(10))
    again = sweep_from_dict(_sweep(factors={"design": "latin_hypercube", "samples": 10, "seed": 3,
                                            "variables": {"gearbox.friction.mu_static":
                                                          {"low": 0.10, "high": 0.20}}}))
    assert [c["gearbox.friction.mu_static"] for c in again.cases()] == list(mu)   # the seed


def test_two_dask_workers_give_the_serial_metrics_and_parquet_reads_back(tmp_path):
    import pandas as pd
    import polars as pl
    path = _write(tmp_path, _sweep())
    serial = _run_cli("sweep", path, "--out", tmp_path / "serial", "--serial", "--quiet")
    assert serial.returncode == 0, serial.stderr
    dask = _run_cli("sweep", path, "--out", tmp_path / "dask", "--workers", "2", "--quiet")
    assert dask.returncode == 0, dask.stderr
    assert "on 2 workers" in dask.stdout, dask.stdout
    a = pd.read_parquet(tmp_path / "serial" / "results.parquet").set_index("key").sort_index()
    b = pd.read_parquet(tmp_path / "dask" / "results.parquet").set_index("key").sort_index()
    assert len(a) == 4 and list(a.index) == list(b.index)
    assert (a[METRICS + ["energy_F1", "passed", "failing"]] ==
            b[METRICS + ["energy_F1", "passed", "failing"]]).all().all()
    assert (a["status"] == "ok").sum() + (a["status"] == "failed").sum() == 4
    # the limit is what decides pass or fail
    assert list(a["passed"]) == list(a["shift_time"] <= 0.33)
    assert set(a.loc[~a["passed"], "failing"]) <= {"shift_time"}
    assert a["passed"].any() and not a["passed"].all()
    # the factors stand beside the metrics; polars reads the same table
    assert {"gearbox.friction.mu_static", "controller.torque_phase_pressure"} <= set(a.columns)
    assert pl.read_parquet(tmp_path / "dask" / "results.parquet").shape == (4, len(a.columns) + 1)


def test_batches_on_local_workers_and_an_existing_cluster_give_the_serial_metrics(tmp_path):
    """The two ways work reaches workers: batches of cases whose files the local workers write
    (here 3 a task, the last batch short), and one case a task on a cluster given by its
    scheduler's address, the client writing the files."""
    import pandas as pd
    from distributed import LocalCluster
    sweep = sweep_from_dict(_sweep())
    run_sweep(sweep, tmp_path / "serial", serial=True, progress=False)
    local = run_sweep(sweep, tmp_path / "local", workers=2, batch=3, progress=False)
    assert local["ran"] == 4 and local["errors"] == 0 and local["workers"] == 2
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        remote = run_sweep(sweep, tmp_path / "remote", scheduler=cluster.scheduler_address,
                           progress=False)
    assert remote["ran"] == 4 and remote["workers"] == 1
    tables = [pd.read_parquet(tmp_path / name / "results.parquet").set_index("key").sort_index()
              for name in ("serial", "local", "remote")]
    for other in tables[1:]:
        assert list(other.index) == list(tables[0].index)
        assert (other[METRICS + ["passed"]] == tables[0][METRICS + ["passed"]]).all().all()


def test_the_metrics_are_those_of_the_closed_loop_run_alone(tmp_path):
    """A case of the sweep equals the same shift run with run_closed_loop and scored with
    shift_reports: nothing of the sweep's machinery changes the numbers."""
    import pandas as pd
    from pgbox_sim.control.shift_control import ShiftController, run_closed_loop
    from pgbox_sim.control.shift_plan import ShiftParams
    from pgbox_sim.model.gearbox_file import load_gearbox
    from pgbox_sim.model.simulator import GearboxSimulator
    data = _sweep(factors={"variables": {}})
    run_sweep(sweep_from_dict(data), tmp_path, serial=True, progress=False)
    row = pd.read_parquet(tmp_path / "results.parquet").iloc[0]
    gb = load_gearbox("six_speed")
    sim = GearboxSimulator(gb, 1e-3)
    prm = ShiftParams()
    sim.reset(3, 150.0, pressures=[prm.holding_pressure if i in gb.gears[3] else 0.0
                                   for i in range(gb.n_clutches)], load_torque=1500.0)
    rows = run_closed_loop(sim, ShiftController(gb, prm), [(0.05, 4)], 1.0)
    nc = gb.n_clutches
    body = np.array([r[:2 + len(gb.inertia_names) + 3 * nc] for r in rows])
    assert body[-1][0] == pytest.approx(1.0)
    # shift time and the gear it reached agree with the plain closed loop
    gears = body[:, 1]
    first4 = body[np.argmax(gears == 4), 0]
    assert row["shift_time"] == pytest.approx(first4 - 0.05, abs=1.5e-3)
    assert row["to_gear"] == 4 and row["from_gear"] == 3 and bool(row["completed"])


def test_a_killed_sweep_resumes_and_runs_only_what_was_left(tmp_path):
    data = _sweep(factors={"design": "full_factorial", "variables": {
        "gearbox.friction.mu_static": [round(0.12 + 0.005 * k, 4) for k in range(12)],
        "controller.torque_phase_pressure": [3.0e5, 4.0e5]}})
    path = _write(tmp_path, data)
    out = tmp_path / "out"
    proc = subprocess.Popen([*CLI, "sweep", str(path), "--out", str(out), "--serial", "--quiet"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    end = time.monotonic() + 120
    while time.monotonic() < end and len(list((out / "cases").glob("*.parquet"))) < 4:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.parquet")}
    assert 4 <= len(before) < 24
    assert not (out / "results.parquet").exists()
    again = _run_cli("sweep", path, "--out", out, "--serial", "--quiet")
    assert again.returncode == 0, again.stderr
    assert f"24 cases ({len(before)} done before, {24 - len(before)} run" in again.stdout
    after = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.parquet")}
    assert len(after) == 24 and all(after[k] == v for k, v in before.items())
    import pandas as pd
    assert len(pd.read_parquet(out / "results.parquet")) == 24


def test_a_failing_case_is_recorded_with_its_error_and_the_sweep_goes_on(tmp_path):
    import pandas as pd
    data = _sweep(factors={"variables": {"case.shift": ["3->4", "3->9"],
                                         "case.input_speed": [150.0, float("nan")]}})
    done = run_sweep(sweep_from_dict(data), tmp_path, serial=True, progress=False)
    assert done["cases"] == 4 and done["errors"] == 3
    df = pd.read_parquet(tmp_path / "results.parquet")
    good = df[(df["case.shift"] == "3->4") & (df["case.input_speed"] == 150.0)]
    assert list(good["status"]) != ["error"] and bool(good["completed"].iloc[0])
    bad = df[df["status"] == "error"]
    assert len(bad) == 3 and (bad["failing"] == "error").all()
    assert bad["error"].str.contains("3->9").sum() == 2
    assert bad["error"].str.contains("non-finite|NaN|nan", regex=True).any(), list(bad["error"])


def test_a_faults_onset_swept_through_a_shift(tmp_path):
    import pandas as pd
    case = {"shift": "3->4", "request_time": 0.05, "input_speed": 150.0, "load_torque": 1500.0,
            "duration": 1.0, "fault": {"kind": "pressure_stuck", "target": "F1", "value": 0.0}}
    data = _sweep(case=case, factors={"variables": {"case.fault.at": [0.0, 0.9]}})
    run_sweep(sweep_from_dict(data), tmp_path, serial=True, progress=False)
    df = pd.read_parquet(tmp_path / "results.parquet").sort_values("case.fault.at")
    before, after = df.iloc[0], df.iloc[1]
    assert not bool(before["completed"])     # the on-coming F1 stuck off from the start
    assert bool(after["completed"]) and 0.0 < after["shift_time"] < 0.5   # stuck after it
    bad = _sweep(case=dict(case, fault={"kind": "pressure_stuck", "target": "F9",
                                        "value": 0.0}), factors={"variables": {}})
    done = run_sweep(sweep_from_dict(bad), tmp_path / "bad", serial=True, progress=False)
    err = pd.read_parquet(tmp_path / "bad" / "results.parquet")["error"].iloc[0]
    assert done["errors"] == 1 and "case.fault.target: 'F9'" in err


MINIMAL_CONTROLLER = '''
class SwapController:
    """The smallest controller: holds a gear; on a request swaps the elements at once."""

    def __init__(self, gearbox, params):
        self.gearbox, self.pressure = gearbox, float(params["pressure"])
        self.target = None

    def request(self, gear):
        self.target = gear

    def on_state(self, t, gear, input_speed, output_speed, slips, locked, **plant):
        hold = self.target if self.target is not None else gear
        if hold is None:
            return None
        closed = self.gearbox.gears[hold]
        return [self.pressure if i in closed else 0.0 for i in range(self.gearbox.n_clutches)]
'''


def test_a_users_controller_class_runs_through_the_documented_interface(tmp_path, monkeypatch):
    import pandas as pd
    (tmp_path / "my_tcu.py").write_text(MINIMAL_CONTROLLER)
    monkeypatch.syspath_prepend(str(tmp_path))
    case = dict(_sweep()["case"], controller="my_tcu:SwapController",
                params={"pressure": 1.0e6})
    data = _sweep(case=case, factors={"variables": {"controller.pressure": [0.6e6, 1.2e6]}},
                  limits={})
    run_sweep(sweep_from_dict(data), tmp_path / "out", serial=True, progress=False)
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(df["status"]) == ["ok", "ok"], list(df["error"])
    assert df["completed"].all() and (df["to_gear"] == 4).all()
    # a harder swap at the higher pressure: the output torque deviates more
    low, high = df.sort_values("controller.pressure")["torque_dev_peak"]
    assert high > low


@pytest.mark.parametrize("change, field", [
    ({"cases": 3}, "sweep"),
    ({"factors": {"design": "sobol", "variables": {}}}, "factors.design"),
    ({"factors": {"variables": {"friction.mu_static": [0.1]}}}, "friction.mu_static"),
    ({"factors": {"variables": {"gearbox.friction.mu_x": [0.1]}}}, "mu_x"),
    ({"factors": {"variables": {"gearbox.clutches.F9.c_F": [0.1]}}}, "F9"),
    ({"factors": {"variables": {"case.speed": [0.1]}}}, "case.speed"),
    ({"factors": {"variables": {"case.fault.onset": [0.1]}}}, "case.fault.onset"),
    ({"case": {"shift": "3->4", "fault": {"kind": "x", "when": 1}}}, "case.fault"),
    ({"factors": {"design": "random", "variables": {}}}, "factors.samples"),
    ({"limits": {"comfort": {"max": 1}}}, "comfort"),
    ({"case": {"shift": "3->4", "duration": -1}}, "case.duration"),
    ({"gearbox": "no_such_box"}, "no_such_box"),
])
def test_bad_sweep_files_exit_2_with_one_line_naming_the_field(tmp_path, change, field):
    path = _write(tmp_path, _sweep(**change))
    proc = _run_cli("sweep", path, "--out", tmp_path / "out", "--serial")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr


def test_sweep_report_prints_the_table_and_draws_the_maps(tmp_path):
    path = _write(tmp_path, _sweep())
    assert _run_cli("sweep", path, "--out", tmp_path / "out", "--serial", "--quiet").returncode == 0
    proc = _run_cli("sweep-report", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("4 cases, 4 shifts scored")
    assert "failing limits: shift_time" in proc.stdout and "3->4" in proc.stdout
    for name in ("shift_time", "torque_dev_peak", "jerk_peak", "energy_total", "pass_fail"):
        assert (tmp_path / "out" / "report" / f"{name}.png").stat().st_size > 5000
    bad = _run_cli("sweep-report", tmp_path / "out", "--x", "gearbox.nothing")
    assert bad.returncode == 2 and "gearbox.nothing" in bad.stderr


def test_the_example_sweeps_load():
    for path in sorted((ROOT / "config" / "sweeps").glob("*.yaml")):
        assert load_sweep(path).cases(), path


def test_a_sweep_runs_where_ros_cannot_be_imported(tmp_path):
    """What a worker runs needs the model and the control packages only."""
    path = _write(tmp_path, _sweep(factors={"variables": {}}))
    script = (f"import sys\nfor m in ('rclpy', 'rosbags', 'pgbox_msgs', 'std_msgs'):\n"
              f"    sys.modules[m] = None\n"
              f"from pgbox_sim.sweeps.sweep_file import load_sweep\n"
              f"from pgbox_sim.sweeps.sweep_run import run_sweep\n"
              f"print(run_sweep(load_sweep({str(path)!r}), {str(tmp_path / 'out')!r}, "
              f"serial=True, progress=False)['rows'])\n")
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "1", proc.stderr[-2000:]
