"""The offline controller contract (testbench/controller_contract.py, docs/testing.md): the
class written in the docs runs from the docs' own text, with its module found beside the suite
file and in the working directory; every form of reply the contract names is taken, the same
pressures the same run; a reply that is no command is the case's error naming what came and
what was expected, never a trace from inside the model; a command gearbox_sim would refuse is
refused as it refuses it, and fails the case's built-in {never: command_rejected}."""
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from pgbox_sim.testbench.controller_contract import PressureReply, commanded_elements
from pgbox_sim.testbench.suite_file import suite_from_dict
from pgbox_sim.testbench.suite_offline import CaseRunError, run_case
from pgbox_sim.testbench.suite_run import run_one
from pgbox_sim.model.powertrain import load_powertrain

ROOT = Path(__file__).resolve().parents[2]
TESTING = ROOT / "docs" / "testing.md"


def _block(language, marker):
    """The code block of docs/testing.md in `language` that contains `marker`."""
    blocks = re.findall(rf"```{language}\n(.*?)```", TESTING.read_text(), re.S)
    found = [b for b in blocks if marker in b]
    assert len(found) == 1, f"one {language} block with {marker!r} in docs/testing.md"
    return found[0]


def test_the_class_of_the_docs_runs_from_their_text(tmp_path):
    """docs/testing.md's my_tcu.py and my_suite.yaml, written out as they stand, pass: from
    their folder, and from another working directory (the module beside the suite file)."""
    (tmp_path / "my_tcu.py").write_text(_block("python", "class RampShift"))
    (tmp_path / "my_suite.yaml").write_text(_block("yaml", "my_tcu:RampShift"))
    cli = [sys.executable, "-m", "pgbox_sim.cli.main", "test"]
    here = subprocess.run(cli + ["my_suite.yaml", "--out", "out"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert here.returncode == 0 and "PASSED  launch_and_second" in here.stdout, \
        here.stdout + here.stderr
    away = subprocess.run(cli + [str(tmp_path / "my_suite.yaml"), "--out", str(tmp_path / "o2")],
                          cwd=ROOT, capture_output=True, text=True)
    assert away.returncode == 0 and "PASSED" in away.stdout, away.stdout + away.stderr


BAD_TCUS = '''
from pgbox_sim.control.shift_control import ShiftEvent

class Holding:
    """Holds 1st with A, B, C; the reply's form chosen by `form`."""
    form = "mapping"

    def __init__(self, gearbox, params):
        self.gb = gearbox
        self.n = 0

    def request(self, gear):
        pass

    def on_state(self, t, gear, input_speed, output_speed, slips, locked, **plant):
        self.n += 1
        hold = {"A": 1.6e6, "B": 1.6e6, "C": 1.6e6, "D": 0.0, "E": 0.0, "TCC": 0.0}
        if self.form == "mapping":
            return hold
        if self.form == "subset":   # all at first, then only the lock-up clutch, ramped
            return hold if self.n == 1 else {"TCC": min(1.0e6, 1.0e3 * self.n)}
        if self.form == "short":
            return [hold[k] for k in ("A", "B", "C", "D", "E", "TCC")]
        if self.form == "full":
            return [hold[k] if k in hold else 0.0 for k in self.gb.clutch_names]
        return self.form_value()

class FiveValues(Holding):
    form = None
    def form_value(self):
        return [1.6e6] * 5

class UnknownElement(Holding):
    form = None
    def form_value(self):
        return {"A": 1.6e6, "Z": 1.0e6}

class ATextReply(Holding):
    form = None
    def form_value(self):
        return "full pressure"

class Negative(Holding):
    form = None
    def form_value(self):
        return {"A": -5.0}

class NotANumber(Holding):
    form = None
    def form_value(self):
        return [float("nan")] * 6

class Subset(Holding):
    form = "subset"

class Short(Holding):
    form = "short"

class Full(Holding):
    form = "full"

class NoOnState:
    def __init__(self, gearbox, params):
        pass
    def request(self, gear):
        pass

class BadEvent(Holding):
    def request(self, gear):
        self.on_event(("accepted", gear))
'''


def _suite(tmp_path, cls, steps=(), duration=0.4, **top):
    (tmp_path / "bad_tcus.py").write_text(BAD_TCUS)
    data = {"name": "contract", "plant": "zf_8hp70_car", "node": {"holding_pressure": 1.6e6},
            "controller": {"python": f"bad_tcus:{cls}"},
            "cases": [{"name": "hold", "duration": duration, "steps": list(steps),
                       "initial": {"gear": 1, "input_speed": 0.0, "engine_speed": 78.5,
                                   "brake": 1.0},
                       "expect": [{"always": "engine_speed", "max": 680.0}]}], **top}
    suite = suite_from_dict(data, tmp_path)
    suite.path = str(tmp_path / "suite.yaml")   # as load_suite sets it: the module beside it
    return suite


@pytest.mark.parametrize("cls, words", [
    ("ATextReply", ["'full pressure'", "a str", "a mapping of element names (A, B, C, D, E, TCC)"]),
    ("NoOnState", ["NoOnState has no method on_state()", "docs/testing.md"]),
])
def test_a_reply_that_is_no_command_is_the_cases_error_naming_it(tmp_path, cls, words):
    suite = _suite(tmp_path, cls)
    result = run_one(suite, suite.cases[0])
    assert result.status == "error", result
    assert result.error.startswith(f"controller.python bad_tcus:{cls}"), result.error
    assert all(w in result.error for w in words), result.error
    assert ".py:" not in result.error   # no trace from inside the model


@pytest.mark.parametrize("cls, words", [
    ("FiveValues", ["5 values with an empty name list, expected 6", "A, B, C, D, E, TCC"]),
    ("UnknownElement", ["clutch_pressures.name: unknown clutch 'Z'"]),
    ("Negative", ["clutch_pressures.pressure[A]: -5.0 Pa is negative"]),
    ("NotANumber", ["clutch_pressures.pressure[A]: nan is not finite"]),
])
def test_a_command_gearbox_sim_would_refuse_is_refused_and_fails_the_case(tmp_path, cls, words):
    """Refused with gearbox_sim's own words, the pressures in force kept, and the case's
    built-in {never: command_rejected} fails naming the first reason, the topic, how many and
    when; allow_rejected_commands lets the case pass."""
    suite = _suite(tmp_path, cls)
    result = run_one(suite, suite.cases[0])
    assert result.status == "failed", result.error
    refused = result.verdicts[-1]
    assert refused.expectation.text == "{never: command_rejected}" and not refused.passed
    assert refused.message.startswith("400 commands refused on clutch_pressures, the first at "
                                      "t = 0.000 s: "), refused.message   # every answer
    assert all(w in refused.message for w in words), refused.message
    assert refused.time == 0.0 and refused.value == 400
    suite = _suite(tmp_path, cls, allow_rejected_commands=True)
    assert run_one(suite, suite.cases[0]).status == "passed"


def test_an_event_without_the_fields_of_one_is_named(tmp_path):
    suite = _suite(tmp_path, "BadEvent", steps=[{"gear": 2}])
    with pytest.raises(CaseRunError, match=r"on_event was given \('accepted', 2\), which lacks t"):
        run_case(suite, suite.cases[0])


def test_the_forms_of_a_reply_give_the_same_run(tmp_path):
    """A mapping of all six, a sequence of six in the named order and one of seven in the
    gearbox's order are the same pressures: the same record to the last bit."""
    records = [run_case(s, s.cases[0]) for s in
               (_suite(tmp_path, c) for c in ("Holding", "Short", "Full"))]
    for other in records[1:]:
        for name in ("pressure_command_A", "pressure_A", "omega_1", "engine_speed"):
            assert np.array_equal(records[0][name], other[name]), name
    assert records[0]["pressure_command_A"][-1] == 1.6e6


def test_a_mapping_changes_only_the_elements_it_names(tmp_path):
    record = run_case(*(lambda s: (s, s.cases[0]))(_suite(tmp_path, "Subset")))
    tcc = record["pressure_command_TCC"]
    assert tcc[-1] > tcc[10] > 0.0                          # the lock-up clutch ramps
    assert np.all(record["pressure_command_A"][2:] == 1.6e6)   # A kept from the first reply
    assert np.all(record["pressure_command_D"][2:] == 0.0)


def test_the_elements_a_controller_commands():
    car = load_powertrain("zf_8hp70_car").gearbox
    assert commanded_elements(car) == ("A", "B", "C", "D", "E", "TCC")
    assert "BRAKE" in car.clutch_names
    reply = PressureReply(car, "here")
    assert reply.read({"TCC": 2.0}, 0.0) == {car.clutch_index("TCC"): 2.0}
    full = reply.read([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 0.0)
    assert len(full) == car.n_clutches and full[car.clutch_index("TCC")] == 6.0
    assert full[car.clutch_index("BRAKE")] == 0.0
    assert reply.read(None, 0.0) is None
