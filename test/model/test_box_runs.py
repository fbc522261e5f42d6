"""Runs of the bundled transmissions' scenarios (config/scenarios/<box>/): the fixed 1 ms step
within compare.py's limits of a tight-tolerance variable-step BDF run with located events, the
energy balance closed, the kinematics kept."""
import numpy as np
import pytest

from conftest import CONFIG, energy_balance
from pgbox_sim.model.run import run_scenario
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.analysis.bdf import run_bdf
from pgbox_sim.analysis.scoring import score

BOXES = ("zf_6hp26", "zf_8hp70", "zf_8hp45", "zf_3hp22", "ford_10r80")
SCENARIOS = sorted(p for box in BOXES for p in (CONFIG / "scenarios" / box).glob("*.yaml"))
IDS = [f"{p.parent.name}/{p.stem}" for p in SCENARIOS]


@pytest.fixture(scope="module")
def runs():
    return {p: run_scenario(load_scenario(p)) for p in SCENARIOS}


def test_every_box_has_scenarios():
    assert {p.parent.name for p in SCENARIOS} == set(BOXES)


@pytest.mark.parametrize("path", SCENARIOS, ids=IDS)
def test_energy_balance_closes(runs, path):
    result = runs[path]
    balance, e = energy_balance(result)
    assert abs(balance) <= 0.005 * abs(e["input"]), e


@pytest.mark.parametrize("path", SCENARIOS, ids=IDS)
def test_kinematics_hold(runs, path):
    result = runs[path]
    gb = result.gearbox
    w = np.column_stack([result.column(f"omega_{i + 1}") for i in range(len(gb.inertia_names))])
    assert np.max(np.abs(w @ gb.constraints.T)) <= 1e-9 * np.max(np.abs(w))


@pytest.mark.parametrize("path", [p for p in SCENARIOS if "table" not in p.read_text()],
                         ids=[i for p, i in zip(SCENARIOS, IDS) if "table" not in p.read_text()])
def test_fixed_step_agrees_with_a_tight_variable_step_run(runs, path):
    scenario = load_scenario(path)
    reference = run_bdf(scenario, rtol=1e-8, atol=1e-8)
    result = score(reference.as_columns(), runs[path].as_columns())
    assert result.passed, result.summary()
    assert [(c, k) for _, c, k, _, _ in reference.events] == \
        [(c, k) for _, c, k, _, _ in runs[path].events]
