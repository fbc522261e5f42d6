"""pgbox-sim falsify (falsify/): a search finds the drive that breaks a requirement and writes
it as a suite case that pgbox-sim test replays with the same robustness; a seed gives the same
evaluations, serially and on local Dask workers; each optimiser is seeded; a bad search file
is exit 2 naming the field; a requirement the budget cannot break leaves exit 0."""
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pyarrow.parquet as pq
import pytest

from pgbox_sim.falsification.optimizers import make_optimizer
from pgbox_sim.falsification.search_file import search_from_dict
from pgbox_sim.falsification.search_run import run_search
from pgbox_sim.model.validate import ConfigError

CLI = [sys.executable, "-m", "pgbox_sim.cli.main"]
SEARCH = """\
name: slow_car
plant: zf_8hp70_car
controller: {example: zf_8hp70_car}
duration: 4.0
initial: {gear: 1, engine_speed: 78.5}
requirements:
  - {stl: "G[0,4](vehicle_speed < %s)", name: SLOW}
  - {always: engine_speed, max: 680.0, name: REV}
inputs:
  pedal: {points: 3, min: 0.0, max: 1.0}
  brake: {points: 2, min: 0.0, max: 0.4, min_spacing: 1.0}
  grade: {min: -0.05, max: 0.1}
optimizer: {kind: %s}
budget: %d
batch: 4
"""


def _search_file(tmp_path, limit=6.0, kind="random", budget=8):
    path = tmp_path / "search.yaml"
    path.write_text(SEARCH % (limit, kind, budget))
    return path


def _robustness(junit):
    case, = ET.parse(junit).getroot().iter("testcase")
    return {p.get("name"): float(p.get("value")) for p in case.iter("property")
            if p.get("name").startswith("robustness.")}


def test_a_search_breaks_the_requirement_and_the_counterexample_replays_it(tmp_path):
    """A car at up to full pedal for 4 s breaks 'slower than 6 m/s': the search says so (exit
    1), writes every evaluation, the counterexample and the report; pgbox-sim test replays
    the counterexample and fails with the same robustness to 1e-9."""
    search = _search_file(tmp_path, kind="cmaes", budget=24)
    out = tmp_path / "out"
    done = subprocess.run(CLI + ["falsify", str(search), "--out", str(out), "--workers", "2",
                                 "--requirement", "SLOW", "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "SLOW: falsified in 1 of 1 runs" in done.stdout
    table = pq.read_table(out / "evaluations.parquet").to_pandas()
    hit = table[table["falsified"]].iloc[0]
    assert hit["robustness.SLOW"] < 0.0 and (table["status"] != "error").all()
    assert set(table["worker"]) and all(w.startswith("tcp://") for w in table["worker"])
    assert {"pedal_0", "brake_gap_1", "grade", "robustness.REV", "wall_s"} <= set(table.columns)
    assert len(table) <= 24 and table["evaluation"].tolist() == list(range(1, len(table) + 1))
    replay = subprocess.run(CLI + ["test", str(out / "counterexample_SLOW.yaml"), "--out",
                                   str(tmp_path / "replay")], capture_output=True, text=True)
    assert replay.returncode == 1, replay.stdout + replay.stderr
    got = _robustness(tmp_path / "replay" / "junit.xml")["robustness.SLOW"]
    assert abs(got - hit["robustness.SLOW"]) <= 1e-9
    report = (out / "report.md").read_text()
    assert "the same to 1e-9" in report and (out / "convergence_SLOW.png").stat().st_size > 0
    assert (out / "counterexample_SLOW.png").stat().st_size > 0


def test_the_same_seed_gives_the_same_evaluations_serially_and_on_dask(tmp_path):
    search = search_from_dict(__import__("yaml").safe_load(
        _search_file(tmp_path, limit=100.0, kind="tpe", budget=8).read_text()))
    cols = lambda t: t[[c for c in t.columns if c.startswith(("x_", "robustness."))]]  # noqa: E731
    runs = []
    for k, how in enumerate(({"serial": True}, {"serial": True}, {"workers": 2})):
        run_search(search, tmp_path / f"o{k}", seed=3, requirements=["SLOW"], progress=False,
                   **how)
        runs.append(cols(pq.read_table(tmp_path / f"o{k}" / "evaluations.parquet").to_pandas()))
    assert len(runs[0]) == 8   # not falsified: the whole budget
    assert runs[0].equals(runs[1]) and runs[0].equals(runs[2])
    other = run_search(search, tmp_path / "o9", seed=4, requirements=["SLOW"], serial=True,
                       progress=False)["SLOW"][0]
    assert [r["x_0"] for r in other] != runs[0]["x_0"].tolist()


@pytest.mark.parametrize("kind", ["random", "cmaes", "tpe"])
def test_each_optimizer_is_seeded_and_stays_in_the_cube(kind):
    def points(seed):
        opt = make_optimizer({"kind": kind}, 5, seed, 4)
        out = []
        for _ in range(3):
            batch = opt.ask()
            opt.tell(batch, [float(np.sum((p - 0.2) ** 2)) for p in batch])
            out += batch
        return np.array(out)
    a, b, c = points(1), points(1), points(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.min() >= 0.0 and a.max() <= 1.0 and a.shape[1] == 5


@pytest.mark.parametrize("edit, words", [
    (("points: 3", "points: 0"), "inputs.pedal.points: 0: expected a whole number 1..100"),
    (("min_spacing: 1.0", "min_spacing: 9.0"), "inputs.brake.min_spacing: 9 s"),
    (("kind: random", "kind: annealing"), "optimizer.kind: 'annealing': expected one of"),
    (("vehicle_speed <", "vehicle_sped <"), "'vehicle_sped' is not a state field"),
    (("name: REV", "name: SLOW"), "requirements[1].name: 'SLOW' is given twice"),
])
def test_a_bad_search_file_is_exit_2_naming_the_field(tmp_path, edit, words):
    path = _search_file(tmp_path)
    path.write_text(path.read_text().replace(*edit))
    done = subprocess.run(CLI + ["falsify", str(path), "--out", str(tmp_path / "o"),
                                 "--serial"], capture_output=True, text=True)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], lines


def test_a_requirement_the_budget_cannot_break_is_exit_0(tmp_path):
    path = _search_file(tmp_path, limit=100.0, budget=4)
    done = subprocess.run(CLI + ["falsify", str(path), "--out", str(tmp_path / "o"), "--serial",
                                 "--quiet", "--requirement", "SLOW"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "SLOW: falsified in 0 of 1 runs" in done.stdout
    assert "not falsified in 4 evaluations" in (tmp_path / "o" / "report.md").read_text()
    assert not (tmp_path / "o" / "counterexample_SLOW.yaml").exists()


def test_a_drive_is_a_case_the_bench_takes_with_steps_on_the_10_ms_grid():
    search = search_from_dict(__import__("yaml").safe_load(SEARCH % (6.0, "random", 8)))
    case, params = search.case([0.0, 0.5, 1.0, 0.25, 0.75, 0.5, 1.0])
    assert [d.name for d in search.dimensions] == ["pedal_0", "pedal_1", "pedal_2", "brake_0",
                                                   "brake_1", "brake_gap_1", "grade"]
    steps = case["steps"]
    assert steps[0] == {"pedal": 0.0} and steps[1] == {"brake": pytest.approx(0.1)}
    assert steps[2]["grade"] == pytest.approx(0.1)   # the range's top: -0.05 + 0.15
    waits = [s["wait"] for s in steps if "wait" in s]
    assert all(abs(w * 100 - round(w * 100)) < 1e-9 for w in waits)
    assert sum(waits) < 4.0 and params == {}
    with pytest.raises(ConfigError, match="inputs: nothing for the search to choose"):
        search_from_dict({**__import__("yaml").safe_load(SEARCH % (6.0, "random", 8)),
                          "inputs": {}})


def test_a_search_and_a_suite_on_a_separate_dask_scheduler_give_the_local_results(tmp_path):
    """A real scheduler and two workers, each a process of its own (dask scheduler, dask
    worker): a search sent there with --scheduler gives the serial run's evaluations, and
    pgbox-sim test --scheduler the local run's verdicts and robustness."""
    import json
    import os
    import time
    bin_dir = os.path.dirname(sys.executable)
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([f"{bin_dir}/dask", "scheduler", "--scheduler-file", str(info),
                               "--port", "0", "--dashboard-address", ":0"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        procs += [subprocess.Popen([f"{bin_dir}/dask", "worker", address, "--nthreads", "1",
                                    "--nworkers", "1", "--no-dashboard"],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                  for _ in range(2)]
        from distributed import Client
        with Client(address) as client:
            client.wait_for_workers(2, timeout=60)
        path = _search_file(tmp_path, limit=100.0, kind="cmaes", budget=8)
        outs = {}
        for how, extra in (("remote", ["--scheduler", address]), ("serial", ["--serial"])):
            done = subprocess.run(CLI + ["falsify", str(path), "--out", str(tmp_path / how),
                                         "--requirement", "SLOW", "--seed", "5", "--quiet",
                                         *extra], capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, done.stdout + done.stderr
            outs[how] = pq.read_table(tmp_path / how / "evaluations.parquet").to_pandas()
        keep = [c for c in outs["serial"].columns if c.startswith(("x_", "robustness."))]
        assert outs["remote"][keep].equals(outs["serial"][keep])
        # and a suite's offline cases: pgbox-sim test --scheduler, the local verdicts
        suite = tmp_path / "suite.yaml"
        suite.write_text(textwrap.dedent("""\
            name: on_the_cluster
            plant: zf_8hp70_car
            controller: {example: zf_8hp70_car}
            offline: true
            cases:
              - name: creep
                initial: {gear: 1, engine_speed: 78.5}
                duration: 2.0
                expect: [{always: vehicle_speed, max: 3.0}]
              - name: launch
                initial: {gear: 1, engine_speed: 78.5}
                duration: 3.0
                steps: [{pedal: 0.5}]
                expect: [{always: vehicle_speed, max: 3.0}]
            """))
        got = {}
        for how, extra in (("remote", ["--scheduler", address]), ("local", [])):
            done = subprocess.run(CLI + ["test", str(suite), "--out", str(tmp_path / f"t_{how}"),
                                         *extra], capture_output=True, text=True, timeout=600)
            assert done.returncode == 1, done.stdout + done.stderr   # launch is too fast
            got[how] = ET.parse(tmp_path / f"t_{how}" / "junit.xml").getroot()
        rho = {how: [(c.get("name"), p.get("name"), p.get("value")) for c in root.iter("testcase")
                     for p in c.iter("property")] for how, root in got.items()}
        assert rho["remote"] == rho["local"] and len(rho["local"]) == 4
        remote = set(outs["remote"]["worker"])   # the two worker processes' addresses
        assert 1 <= len(remote) <= 2 and all(w.startswith("tcp://") for w in remote), remote
        assert all(w.startswith("local:") for w in outs["serial"]["worker"])
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_a_list_of_faults_is_a_choice_and_each_is_checked_where_it_stands():
    """inputs.fault as a list: a fault_choice dimension picks one, each alternative with its
    own dimensions; a bad alternative is named by its index."""
    import yaml
    data = yaml.safe_load(SEARCH % (6.0, "random", 8))
    data["inputs"]["fault"] = [
        {"kind": "pressure_stuck", "target": ["C", "E"], "value": 0.0, "at": {"min": 1.0,
                                                                             "max": 3.0}},
        {"kind": "sensor_dropout", "target": ["output"], "at": 2.0}]
    search = search_from_dict(data)
    names = [d.name for d in search.dimensions]
    assert names[-4:] == ["fault_choice", "fault0_target", "fault0_at", "fault1_target"]
    x = [0.5] * len(names)
    x[names.index("fault_choice")], x[names.index("fault0_target")] = 0.2, 0.9
    x[names.index("fault0_at")] = 0.5
    case, _ = search.case(x)
    fault, = [s["fault"] for s in case["steps"] if "fault" in s]
    assert fault == {"kind": "pressure_stuck", "target": "E", "value": 0.0}
    x[names.index("fault_choice")] = 0.9
    case, _ = search.case(x)
    fault, = [s["fault"] for s in case["steps"] if "fault" in s]
    assert fault == {"kind": "sensor_dropout", "target": "output"}
    data["inputs"]["fault"][1]["target"] = ["Z9"]
    with pytest.raises(ConfigError, match=r"inputs\.fault\[1\]\.target: 'Z9'"):
        search_from_dict(data)
