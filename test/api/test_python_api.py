"""The Python API (pgbox_sim.api, docs/python.md): the documented snippet runs as shown, from
the docs' own text, and gives named columns; a drive is the bench's offline case (the same
record); a car starts at rest; errors name the field."""
import re
from pathlib import Path

import numpy as np
import pytest

import pgbox_sim as pg
from pgbox_sim.model.validate import ConfigError

ROOT = Path(__file__).resolve().parents[2]
PYTHON_MD = ROOT / "docs" / "python.md"


def test_the_code_blocks_of_python_md_run_as_shown(tmp_path, monkeypatch):
    """Every ```python block of docs/python.md, in order, in one namespace, from the
    repository's root (its paths are the docs'); the plot is written where the docs say."""
    monkeypatch.chdir(ROOT)
    blocks = re.findall(r"```python\n(.*?)```", PYTHON_MD.read_text(), re.S)
    assert len(blocks) >= 2
    space = {}
    monkeypatch.setattr("pgbox_sim.api.simulate.Run.plot",
                        lambda self, path, _plot=pg.Run.plot: _plot(self, tmp_path / path))
    search = pg.falsify   # its directory under tmp_path too
    monkeypatch.setattr(pg, "falsify", lambda path, out, **kw: search(path, tmp_path / out, **kw))
    for block in blocks:
        exec(compile(block, str(PYTHON_MD), "exec"), space)
    df, run, suite = space["df"], space["run"], space["suite"]
    assert df.index.name == "t" and {"engine_speed", "vehicle_speed", "slip_A", "omega_1",
                                     "pressure_command_TCC", "gear"} <= set(df.columns)
    assert {"from_gear", "to_gear", "shift_time", "jerk_peak"} <= set(run.shifts.columns)
    assert list(run.shifts["to_gear"][:2]) == [2, 3]                 # 1->2, 2->3 at 30 %
    assert list(run.events.columns) == ["t", "kind", "from_gear", "to_gear", "message"]
    assert (tmp_path / "launch.png").stat().st_size > 10_000
    assert suite.passed is True
    table = suite.to_pandas()
    assert {"case", "expectation", "passed", "time", "value", "worst", "limit"} <= set(table)
    assert len(table) == sum(len(c.expect) for c in suite.suite.cases)
    assert 0.5 < space["held"].to_pandas()["vehicle_speed"].iloc[-1] < 10.0
    assert len(space["box"].shifts) == 1
    found = space["found"]   # the falsification block: AT2 broken, its table and its file
    assert found.falsified == {"AT2": True} and space["table"]["robustness.AT2"].min() < 0.0
    assert found.counterexamples["AT2"].is_file() and "robustness" in table.columns


def test_a_drive_is_the_benchs_offline_case():
    """pg.simulate and a suite's case of the same values give the same record."""
    from pgbox_sim.testbench.suite_file import suite_from_dict
    from pgbox_sim.testbench.suite_offline import run_case
    initial = {"gear": 1, "input_speed": 0.0, "engine_speed": 78.5, "brake": 1.0}
    steps = [{"brake": 0.0, "wait": 0.5}, {"pedal": 0.4}]
    run = pg.simulate("zf_8hp70_car", duration=4.0, initial=initial, steps=steps,
                      controller="zf_8hp70_car")
    suite = suite_from_dict({"name": "s", "plant": "zf_8hp70_car",
                             "node": {"holding_pressure": 1.6e6},
                             "controller": {"example": "zf_8hp70_car"}, "offline": True,
                             "cases": [{"name": "c", "initial": initial, "duration": 4.0,
                                        "steps": steps,
                                        "expect": [{"never": "shift_failed"}]}]})
    record = run_case(suite, suite.cases[0])
    for name in ("engine_speed", "vehicle_speed", "slip_A", "pressure_command_B"):
        assert np.array_equal(run.record[name], record[name]), name


def test_a_car_starts_at_rest_unless_the_case_says_otherwise():
    """initial {gear: 1, engine_speed: 78.5, brake: 1.0}: standing, the brake holding it, not
    rolling at 3.5 m/s against its brake (gearbox_sim's default input speed)."""
    run = pg.simulate("zf_8hp70_car", duration=0.5,
                      initial={"gear": 1, "engine_speed": 78.5, "brake": 1.0})
    df = run.to_pandas()
    assert abs(df["vehicle_speed"].iloc[0]) < 1e-9 and abs(df["vehicle_speed"]).max() < 0.01
    assert abs(df["vehicle_acceleration"]).max() < 0.5          # no 16 m/s^2 of braking
    rolling = pg.simulate("zf_8hp70_car", duration=0.2,
                          initial={"gear": 5, "output_speed": 143.2, "engine_speed": 190.0})
    first = rolling.to_pandas().iloc[0]
    assert first["vehicle_speed"] == pytest.approx(15.0, rel=0.01)   # 143.2 rad/s: 15 m/s


def test_speeds_that_contradict_the_gear_are_refused_naming_both():
    with pytest.raises(ConfigError, match=r"cases\[0\].initial: input_speed 150 and "
                                          r"output_speed 0 .* contradict .* gear 1"):
        pg.simulate("zf_8hp70_car", duration=1.0,
                    initial={"gear": 1, "input_speed": 150.0, "output_speed": 0.0})


def test_bad_input_names_the_field():
    with pytest.raises(ConfigError, match=r"cases\[0\].steps\[0\]"):
        pg.simulate("zf_8hp70_car", duration=1.0, steps=[{"pedal": 0.2, "brake": 0.3}])
    with pytest.raises(ConfigError, match="duration"):
        pg.simulate("zf_8hp70_car")
    with pytest.raises(ConfigError, match="no_such_plant"):
        pg.load_plant("no_such_plant")
    with pytest.raises(ConfigError, match="cases: 'nope' is not a case"):
        pg.run_suite(ROOT / "config/tests/zf_8hp70_car.yaml", offline=True, cases=["nope"])
    with pytest.raises(RuntimeError, match="on_state returned 'x'"):
        class Bad:
            def request(self, gear):
                pass

            def on_state(self, *args, **kw):
                return "x"
        pg.simulate("zf_8hp70_car", duration=0.2, controller=Bad())


def test_the_api_is_imported_when_first_asked_for():
    """import pgbox_sim stays light: the nodes import the package too."""
    import subprocess
    import sys
    code = ("import sys, pgbox_sim; print('pgbox_sim.api.simulate' in sys.modules, "
            "'pandas' in sys.modules); pgbox_sim.simulate; "
            "print('pgbox_sim.api.simulate' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    assert out.split() == ["False", "False", "True"], out
