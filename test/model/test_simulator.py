"""Runs of the fixed-step model: accuracy against the reference, invariants, energy, tie-ups."""
import subprocess
import sys

import numpy as np
import pytest

from conftest import CONFIG, DATA, REFERENCE_SCENARIOS, SHARED_REFERENCE, energy_terms
from pgbox_sim.model.gearbox_file import load_gearbox
from pgbox_sim.model.simulator import GearboxSimulator
from pgbox_sim.model.run import run_scenario
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.model.run_csv import read_run_csv
from pgbox_sim.analysis.scoring import SPEED_TOL_PCT, score


@pytest.fixture(scope="module")
def runs():
    return {name: run_scenario(load_scenario(DATA / f"{name}.yaml"))
            for name in REFERENCE_SCENARIOS}


@pytest.mark.parametrize("name", REFERENCE_SCENARIOS)
def test_reference_scenario_within_compare_limits(runs, name):
    result = score(read_run_csv(DATA / f"{name}.ref.csv"), runs[name].as_columns())
    assert result.passed, result.summary()
    assert result.speed_err_pct < SPEED_TOL_PCT / 4  # with margin, not on the edge


@pytest.mark.parametrize("name", REFERENCE_SCENARIOS)
def test_event_times_match_reference_events(runs, name):
    ref = np.genfromtxt(DATA / f"{name}.ref.events.csv", delimiter=",", names=True,
                        dtype=None, encoding="utf-8")
    got = {(c, kind): t for t, c, kind, _, _ in runs[name].events}
    for row in np.atleast_1d(ref):
        assert got[(row["clutch"], row["event"])] == pytest.approx(row["t"], abs=1e-4)


@pytest.mark.parametrize("name", REFERENCE_SCENARIOS)
def test_independent_compare_py_passes(runs, name, tmp_path):
    """The reference's own scorer (a copy in test/data, unchanged) accepts the run."""
    out = tmp_path / f"{name}.csv"
    runs[name].write_csv(out)
    proc = subprocess.run([sys.executable, str(DATA / "compare.py"),
                           str(DATA / f"{name}.ref.csv"), str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert proc.stdout.strip().splitlines()[-1].startswith("SUMMARY: PASS")


def test_reference_data_is_an_unedited_copy():
    """test/data holds the reference results as they were given; where the original is beside
    this checkout (the developers' machines, CI) the copy must equal it byte for byte."""
    if not SHARED_REFERENCE.is_dir():
        pytest.skip("the original reference directory is not beside this checkout")
    copies = [p for p in DATA.iterdir() if p.suffix in (".csv", ".yaml", ".py")]
    assert {p.name for p in copies} >= {"compare.py", *(f"{n}.ref.csv" for n in REFERENCE_SCENARIOS)}
    for path in copies:
        assert path.read_bytes() == (SHARED_REFERENCE / path.name).read_bytes(), path.name


@pytest.mark.parametrize("name", REFERENCE_SCENARIOS)
def test_kinematic_constraints_hold_over_the_run(runs, name):
    result = runs[name]
    gb = result.gearbox
    w = np.column_stack([result.column(f"omega_{i + 1}") for i in range(len(gb.inertia_names))])
    scale = np.max(np.abs(w))
    assert np.max(np.abs(w @ gb.constraints.T)) <= 1e-9 * scale
    for c in gb.clutch_names:
        locked = result.column(f"locked_{c}") > 0.5
        if locked.any():
            assert np.max(np.abs(result.column(f"slip_{c}")[locked])) <= 1e-9 * scale


@pytest.mark.parametrize("scenario", [DATA / "upshift_3_4.yaml", DATA / "downshift_4_3.yaml",
                                      CONFIG / "scenarios" / "two_speed" / "two_speed_1_2.yaml"])
def test_energy_balance_over_a_shift(scenario):
    result = run_scenario(load_scenario(scenario))
    e = energy_terms(result)
    assert e["clutch"] > 0.0
    balance = e["input"] - e["load"] - (e["kinetic"] + e.get("spring", 0.0)
                                        + e.get("damper", 0.0) + e["clutch"])
    assert abs(balance) <= 0.005 * abs(e["input"]), e


def test_clutch_dissipation_is_never_negative(runs):
    for result in runs.values():
        for c in result.gearbox.clutch_names:
            power = result.column(f"torque_{c}") * result.column(f"slip_{c}")
            assert power.min() >= -1e-6 * max(1.0, np.abs(power).max()), c


def test_second_topology_runs_and_shifts():
    result = run_scenario(load_scenario(CONFIG / "scenarios" / "two_speed" / "two_speed_1_2.yaml"))
    gb = result.gearbox
    assert gb.ratio(1) == pytest.approx(3.0)
    assert gb.ratio(2) == pytest.approx(1.0)
    w_in, w_out = result.column("omega_1"), result.column("omega_4")
    assert w_in[0] / w_out[0] == pytest.approx(3.0, rel=1e-9)
    assert w_in[-1] / w_out[-1] == pytest.approx(1.0, rel=1e-4)
    kinds = [(c, kind) for _, c, kind, _, _ in result.events]
    assert kinds == [("B", "unlock"), ("C", "lock")]


def test_redundant_tie_up_locks_do_not_break_the_solve(six_speed):
    """At standstill with F1..F5 pressurised everything locks: F3, F4, F5 over-constrain the
    base gearbox (3 locks on 2 speeds). The solve must stay finite, hold the box still and
    balance every generalized force with the minimum-norm reactions."""
    sim = GearboxSimulator(six_speed, 1e-3)
    p = [1.0e6] * 5 + [0.0]
    sim.reset(3, 0.0, pressures=p, load_torque=0.0)
    for _ in range(200):
        sim.step(p, None, 0.0)
    assert set(sim.locked[:5]) == {True}
    assert np.max(np.abs(sim.speeds)) < 1e-9
    T = np.array(sim.torques)
    assert np.all(np.isfinite(T))
    locked = [i for i in range(6) if sim.locked[i]]
    G = six_speed.G[locked]
    f = sim.modes.B @ np.array([sim.input_torque, 0.0] + [0.0] * 6) \
        - six_speed.shaft_row * sim.shaft_torque
    residual = f - G.T @ T[locked]
    assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(f))
    # minimum norm: no component in the null space of G^T
    null = np.linalg.svd(G.T)[2][np.linalg.matrix_rank(G):]
    assert np.max(np.abs(null @ T[locked])) < 1e-6 * np.max(np.abs(T))


def test_clutch_without_pressure_cannot_stay_locked(six_speed):
    sim = GearboxSimulator(six_speed, 1e-3)
    p = [0.0] * 6
    p[six_speed.clutch_index("F4")] = 1.0e6  # F2 of gear 3 has no pressure
    sim.reset(3, 150.0, pressures=p, load_torque=4000.0)
    assert sim.locked[six_speed.clutch_index("F2")] is False
    assert sim.locked[six_speed.clutch_index("F4")] is True


def test_second_order_convergence(tmp_path):
    """Halving the step reduces the error against the reference roughly fourfold."""
    ref = read_run_csv(DATA / "upshift_3_4.ref.csv")
    errors = []
    for dt in (0.002, 0.001):
        sc = load_scenario(DATA / "upshift_3_4.yaml")
        sc = type(sc)(**{**sc.__dict__, "dt": dt})
        res = run_scenario(sc).as_columns()
        t = res["t"]
        window = (t > 0.05) & (t < 0.3)  # smooth part before the first event
        y_ref = np.interp(t[window], ref["t"], ref["shaft_torque"])
        errors.append(np.max(np.abs(res["shaft_torque"][window] - y_ref)))
    assert errors[0] / errors[1] > 2.8, errors
