"""The offline CLI: the CSV contract, plots, and every kind of bad input (exit 2, one line)."""
import copy

import numpy as np
import pytest
import yaml

from conftest import CONFIG, DATA, upshift_dict
from pgbox_sim.cli.main import main
from pgbox_sim.model.run_csv import csv_columns, read_run_csv

HEADER = ("t,omega_1,omega_2,omega_3,omega_4,omega_5,omega_6,omega_7,omega_8,"
          "slip_F1,slip_F2,slip_F3,slip_F4,slip_F5,slip_F6,"
          "torque_F1,torque_F2,torque_F3,torque_F4,torque_F5,torque_F6,"
          "locked_F1,locked_F2,locked_F3,locked_F4,locked_F5,locked_F6,"
          "shaft_torque,input_torque,load_torque")


def test_run_writes_the_csv_contract_and_a_plot(tmp_path, capsys):
    out, png, ev = tmp_path / "run.csv", tmp_path / "run.png", tmp_path / "ev.csv"
    assert main(["run", str(DATA / "upshift_3_4.yaml"), "--out", str(out), "--plot", str(png),
                 "--events", str(ev)]) == 0
    assert out.read_text().splitlines()[0] == HEADER
    cols = read_run_csv(out)
    assert cols["t"].size == 1501
    np.testing.assert_allclose(np.diff(cols["t"]), 1e-3, rtol=1e-9)
    assert set(np.unique(cols["locked_F1"])) == {0.0, 1.0}
    assert png.stat().st_size > 10000 and png.read_bytes()[:4] == b"\x89PNG"
    assert "F1,lock" in ev.read_text()
    assert main(["score", str(DATA / "upshift_3_4.ref.csv"), str(out)]) == 0
    assert "PASS" in capsys.readouterr().out


def test_run_with_the_bdf_solver_meets_the_reference_too(tmp_path, capsys):
    """--solver bdf: the variable-step comparison run through the CLI, the same contract, and
    the reference's limits met (its events located by solve_ivp)."""
    out, ev = tmp_path / "bdf.csv", tmp_path / "bdf.events.csv"
    assert main(["run", str(DATA / "upshift_3_4.yaml"), "--out", str(out), "--events", str(ev),
                 "--solver", "bdf", "--rtol", "1e-6"]) == 0
    assert out.read_text().splitlines()[0] == HEADER
    assert read_run_csv(out)["t"].size == 1501
    assert "F1,lock" in ev.read_text() and "F2,unlock" in ev.read_text()
    assert main(["score", str(DATA / "upshift_3_4.ref.csv"), str(out)]) == 0
    assert "PASS" in capsys.readouterr().out


def test_header_matches_reference_files():
    ref_header = (DATA / "upshift_3_4.ref.csv").read_text().splitlines()[0]
    assert ref_header == HEADER


def test_numeric_strings_are_numbers(write_yaml, tmp_path):
    # PyYAML loads 1.0e6 as a string; the loader accepts it (the reference files rely on it)
    data = upshift_dict()
    assert isinstance(data["pressures"]["F4"][0][1], str)
    assert main(["run", str(write_yaml(data)), "--out", str(tmp_path / "r.csv")]) == 0


def _set(path, value):
    def edit(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        if value is _DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value
        return data
    return edit


_DELETE = object()

SCENARIO_CASES = [
    ("missing key", _set(["duration"], _DELETE), ["duration"]),
    ("unknown key", _set(["durations"], 2.0), ["durations"]),
    ("unknown initial key", _set(["initial", "speed"], 3.0), ["initial", "speed"]),
    ("negative pressure", _set(["pressures", "F1", 1], [0.3, -5.0]), ["pressures.F1[1]", "-5.0"]),
    ("nan pressure", _set(["pressures", "F1", 1], [0.3, float("nan")]), ["pressures.F1[1]", "nan"]),
    ("inf pressure", _set(["pressures", "F2", 0], [0.0, float("inf")]), ["pressures.F2[0]", "inf"]),
    ("text pressure", _set(["pressures", "F2", 0], [0.0, "high"]), ["pressures.F2[0]", "high"]),
    ("unknown clutch", _set(["pressures", "F9"], [[0.0, 1.0]]), ["pressures.F9", "F9"]),
    ("non-increasing", _set(["pressures", "F1", 2], [0.30, 1.0]), ["pressures.F1[2]", "increasing"]),
    ("dt zero", _set(["dt"], 0.0), ["dt", "0.0"]),
    ("dt negative", _set(["dt"], -0.001), ["dt", "-0.001"]),
    ("dt over duration", _set(["dt"], 5.0), ["dt", "5.0"]),
    ("gear not in table", _set(["initial", "gear"], 9), ["initial.gear", "9"]),
    ("gear not a gear", _set(["initial", "gear"], "X"), ["initial.gear", "X"]),
    ("speeds violate gear", _set(["initial", "output_speed"], 10.0), ["initial", "10.0"]),
    ("bad input torque type", _set(["input_torque", "type"], "ramp"), ["input_torque.type", "ramp"]),
    ("table without points", _set(["input_torque"], {"type": "table"}), ["input_torque", "points"]),
    ("table out of order", _set(["input_torque"], {"type": "table", "points": [[0.5, 1.0], [0.2, 2.0]]}),
     ["input_torque.points[1]", "0.2"]),
    ("constant without value", _set(["input_torque"], {"type": "constant"}), ["input_torque", "value"]),
    ("non-numeric load", _set(["load_torque"], "heavy"), ["load_torque", "heavy"]),
]


@pytest.mark.parametrize("label, edit, expected", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario_exits_2_naming_field_and_value(label, edit, expected, write_yaml, tmp_path,
                                                     capsys):
    path = write_yaml(edit(upshift_dict()))
    assert main(["run", str(path), "--out", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    for text in expected:
        assert text in err, err
    assert not (tmp_path / "r.csv").exists()


def test_neutral_needs_output_speed(write_yaml, tmp_path, capsys):
    data = upshift_dict()
    data["initial"] = {"gear": "N", "input_speed": 50.0}
    assert main(["run", str(write_yaml(data)), "--out", str(tmp_path / "r.csv")]) == 2
    assert "initial.output_speed" in capsys.readouterr().err
    data["initial"]["output_speed"] = 20.0
    assert main(["run", str(write_yaml(data)), "--out", str(tmp_path / "r.csv")]) == 0


def _gearbox_edit(fn):
    def edit(data):
        fn(data)
        return data
    return edit


TOPOLOGY_CASES = [
    ("zero inertia", _gearbox_edit(lambda d: d["inertias"][2].update(inertia=0.0)),
     ["inertias[2].inertia", "0.0"]),
    ("negative inertia", _gearbox_edit(lambda d: d["inertias"][0].update(inertia=-1.0)),
     ["inertias[0].inertia", "-1.0"]),
    ("k = 1", _gearbox_edit(lambda d: d["planetary_sets"][1].update(k=1.0)),
     ["planetary_sets[1].k", "1.0"]),
    ("clutch joins itself", _gearbox_edit(lambda d: d["clutches"][0].update(inertias=["J1", "J1"])),
     ["clutches[0].inertias", "J1", "itself"]),
    ("no freedom", _gearbox_edit(lambda d: d["planetary_sets"].extend(
        [dict(s, k=s["k"] - 0.5, name=f"extra{i}") for i, s in enumerate(d["planetary_sets"])])),
     ["planetary_sets", "8 constraints on 8 inertias", "freedom"]),
    ("unknown inertia", _gearbox_edit(lambda d: d["planetary_sets"][0].update(sun="J9")),
     ["planetary_sets[0].sun", "J9"]),
    ("dependent speeds", _gearbox_edit(lambda d: d.update(generalized_speeds=["J1", "J2", "J3", "J8"])),
     ["generalized_speeds"]),
    ("unknown gear clutch", _gearbox_edit(lambda d: d["gears"]["1"].update(closed=["F2", "F7"])),
     ["gears.1.closed[1]", "F7"]),
    ("bad kind", _gearbox_edit(lambda d: d["clutches"][1].update(kind="band")),
     ["clutches[1].kind", "band"]),
]


@pytest.mark.parametrize("label, edit, expected", TOPOLOGY_CASES, ids=[c[0] for c in TOPOLOGY_CASES])
def test_singular_topology_exits_2(label, edit, expected, write_yaml, tmp_path, capsys):
    data = edit(copy.deepcopy(yaml.safe_load((CONFIG / "gearboxes" / "six_speed.yaml").read_text())))
    gb_path = write_yaml(data, "gearbox.yaml")
    scenario = upshift_dict()
    scenario["gearbox"] = str(gb_path)
    assert main(["run", str(write_yaml(scenario)), "--out", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    for text in expected:
        assert text in err, err


def test_missing_files_exit_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "r.csv")]) == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert main(["run", str(DATA / "upshift_3_4.yaml"), "--out", str(tmp_path / "r.csv"),
                 "--gearbox", str(tmp_path / "missing_box.yaml")]) == 2
    assert "missing_box.yaml" in capsys.readouterr().err


def test_not_yaml_exits_2(write_yaml, tmp_path, capsys):
    path = write_yaml("duration: [1, 2\n")
    assert main(["run", str(path), "--out", str(tmp_path / "r.csv")]) == 2
    assert "not valid YAML" in capsys.readouterr().err


def test_progress_for_long_runs(write_yaml, tmp_path, capsys):
    data = upshift_dict()
    data["duration"] = 20.0
    assert main(["run", str(write_yaml(data)), "--out", str(tmp_path / "r.csv")]) == 0
    err = capsys.readouterr().err
    assert "100%" in err and "50%" in err


def test_columns_for_another_gearbox():
    from pgbox_sim.model.gearbox_file import load_gearbox
    cols = csv_columns(load_gearbox(CONFIG / "gearboxes" / "two_speed.yaml"))
    assert cols[:5] == ["t", "omega_1", "omega_2", "omega_3", "omega_4"]
    assert "locked_C" in cols and cols[-3:] == ["shaft_torque", "input_torque", "load_torque"]


def test_quality_of_a_csv_prints_the_table(capsys):
    assert main(["quality", str(DATA / "upshift_3_4.ref.csv")]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.split()[:1] == ["3->4"])
    shift_time, e_f1 = float(row.split()[2]), float(row.split()[3])
    assert 0.3 < shift_time < 0.5 and e_f1 > 5e4


@pytest.mark.parametrize("args,needle", [
    (["plot", "/nonexistent/run.csv", "--out", "x.png"], "/nonexistent/run.csv"),
    (["quality", str(DATA)], "not a rosbag2 directory"),
    (["quality", str(DATA / "upshift_3_4.yaml")], "neither a rosbag2 directory nor a run CSV"),
])
def test_plot_and_quality_name_bad_input(args, needle, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args,needle", [
    (["--topic", "speed"], "--topic 'speed' is not a gearbox topic"),
    (["--duration", "-1", "--out", "/tmp/pgbox_never_written"], "--duration -1.0: must be > 0"),
    (["--out", str(DATA)], "exists already"),
])
def test_recorder_refuses_bad_arguments(args, needle, capsys):
    from pgbox_sim.recording.record import main as record_main
    assert record_main(args) == 2
    assert needle in capsys.readouterr().err


def test_info_tables_of_a_box(capsys):
    assert main(["info", "zf_3hp22"]) == 0
    out = capsys.readouterr().out
    assert "1E    FWD LR           2.7331" in out and "spread 2.733" in out
    assert "OWC>B2 F" in out          # 1->2 is a freewheel shift: apply B2, OWC frees itself
    assert "-1.733" in out            # the freewheel's static torque in 1st per unit input


def test_info_json_has_every_table(capsys):
    import json
    assert main(["info", str(CONFIG / "gearboxes" / "zf_8hp70.yaml"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    gears = {g["gear"]: g for g in data["gears"]}
    assert gears["1"]["closed"] == ["A", "B", "C"] and round(gears["1"]["ratio"], 3) == 4.696
    assert gears["1"]["step"] == pytest.approx(4.6957 / 3.1304, rel=1e-4)
    assert data["spread"] == pytest.approx(4.6957 / 0.6667, rel=1e-3)
    kinds = {(s["from"], s["to"]): s["kind"] for s in data["shifts"]}
    assert kinds[("1", "2")] == "single swap" and kinds[("1", "4")] == "double swap"
    # static balance of every gear: output torque = ratio x input torque
    for key, st in data["static_torque"].items():
        assert st["output"] == pytest.approx(gears[key]["ratio"], rel=1e-9)
    # a closed element does not slip; the slips of 8th: D, E, A closed
    assert data["slip_speed"]["8"]["D"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["planetary_sets"][2].update(k=-1.7), ["planetary_sets[2].k", "-1.7"]),
    (lambda d: d["gears"]["3"].update(closed=["B", "C"]), ["gears.3.closed", "free degree"]),
])
def test_info_on_a_bad_gearbox_file_exits_2_with_one_line(edit, words, write_yaml, capsys):
    data = yaml.safe_load((CONFIG / "gearboxes" / "zf_8hp70.yaml").read_text())
    edit(data)
    assert main(["info", str(write_yaml(data, "box.yaml"))]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err


def test_quality_and_plot_find_the_gearbox_of_a_run_themselves(tmp_path, capsys):
    csv = tmp_path / "r.csv"
    assert main(["run", str(CONFIG / "scenarios" / "zf_8hp70" / "upshift_3_4.yaml"),
                 "--out", str(csv)]) == 0
    capsys.readouterr()
    assert main(["quality", str(csv)]) == 0          # the elements A..E of the 8HP70
    out = capsys.readouterr().out
    assert "3->4" in out and "E_D" in out
    assert main(["plot", str(csv), "--out", str(tmp_path / "r.png")]) == 0
    assert (tmp_path / "r.png").stat().st_size > 10000
    cols = read_run_csv(csv)
    foreign = tmp_path / "foreign.csv"
    header = ",".join(c.replace("_A", "_Q") for c in cols)
    foreign.write_text(header + "\n" + csv.read_text().split("\n", 1)[1])
    assert main(["quality", str(foreign)]) == 2
    assert "pass --gearbox" in capsys.readouterr().err
