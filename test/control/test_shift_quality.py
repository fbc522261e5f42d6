"""Shift-quality metrics against values computed here, independently, from the raw run CSV."""
import csv
from pathlib import Path

import numpy as np
import pytest

from pgbox_sim.model.run_csv import read_run_csv
from pgbox_sim.control.shift_quality import (LiveShiftMeter, find_shifts, format_table, shift_quality,
                                     shift_reports)

DATA = Path(__file__).resolve().parents[1] / "data"
REQUEST_S = 0.30      # [s] the scenario's pressures start to move here (upshift_3_4.yaml)
SETTLE_S = 0.2


def raw_rows(name):
    with open(DATA / name, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def first_lock_time(rows, closed, t_from):
    """First time at or after t_from at which exactly the elements `closed` are locked."""
    for r in rows:
        locked = {k[len("locked_"):] for k, v in r.items() if k.startswith("locked_") and v > 0.5}
        if r["t"] >= t_from - 1e-12 and locked == set(closed):
            return r["t"]
    return None


def trapezoid_energy(rows, clutch, t0, t1):
    """[J] sum of trapezoids of |torque * slip| between t0 and t1."""
    e = 0.0
    for a, b in zip(rows, rows[1:]):
        if a["t"] >= t0 - 1e-12 and b["t"] <= t1 + 1e-12:
            pa = abs(a[f"torque_{clutch}"] * a[f"slip_{clutch}"])
            pb = abs(b[f"torque_{clutch}"] * b[f"slip_{clutch}"])
            e += 0.5 * (pa + pb) * (b["t"] - a["t"])
    return e


@pytest.fixture(scope="module")
def upshift():
    return read_run_csv(DATA / "upshift_3_4.ref.csv"), raw_rows("upshift_3_4.ref.csv")


def test_upshift_metrics_equal_an_independent_computation(six_speed, upshift):
    stream, rows = upshift
    q = shift_quality(stream, six_speed, REQUEST_S, 3, 4)
    t_lock = first_lock_time(rows, {"F1", "F4"}, REQUEST_S)
    assert q.completed and q.shift_time == pytest.approx(t_lock - REQUEST_S, abs=1e-12)
    for c in ["F1", "F2", "F3", "F4", "F5", "F6"]:
        expected = trapezoid_energy(rows, c, REQUEST_S, t_lock + SETTLE_S)
        assert q.clutch_energy[c] == pytest.approx(expected, rel=1e-9, abs=1e-9), c
    assert q.clutch_energy["F1"] > 5e4      # the on-coming element takes the inertia phase
    # flare: input above the higher synchronous speed, r3 * w_out
    r3 = six_speed.ratio(3)
    flare = max(0.0, max(r["omega_1"] - r3 * r["omega_8"] for r in rows
                         if REQUEST_S <= r["t"] <= t_lock + SETTLE_S))
    assert q.flare == pytest.approx(flare, abs=1e-9)
    # jerk from central second differences (interior samples of the window)
    win = [r for r in rows if REQUEST_S <= r["t"] <= t_lock + SETTLE_S]
    h = rows[1]["t"] - rows[0]["t"]
    j = [abs(c["omega_8"] - 2 * b["omega_8"] + a["omega_8"]) / h ** 2
         for a, b, c in zip(win, win[1:], win[2:])]
    assert q.jerk_peak == pytest.approx(max(j), rel=0.1)
    assert q.torque_dev_peak >= q.torque_dev_rms > 0.0


def test_clutch_energy_closes_the_energy_balance(six_speed, upshift):
    """Dissipated energy = work in - work out - stored energy change - shaft damping loss."""
    stream, rows = upshift
    gb = six_speed
    t0, t1 = REQUEST_S, rows[-1]["t"]
    q = shift_quality(stream, gb, t0, 3, 4, settle=10.0)
    win = [r for r in rows if t0 - 1e-12 <= r["t"] <= t1 + 1e-12]
    shaft = gb.shaft_names
    k, d = gb.stiffness, gb.damping
    i_from, i_to = (gb.inertia_names.index(n) + 1 for n in shaft)

    def stored(r):
        ke = sum(0.5 * gb.inertia[i] * r[f"omega_{i + 1}"] ** 2 for i in range(len(gb.inertia)))
        mc = r["shaft_torque"] - d * (r[f"omega_{i_from}"] - r[f"omega_{i_to}"])  # My = Mc + mu*dw
        return ke + mc ** 2 / (2.0 * k)

    def net_power(r):
        dw = r[f"omega_{i_from}"] - r[f"omega_{i_to}"]
        return r["input_torque"] * r["omega_1"] - r["load_torque"] * r["omega_8"] - d * dw ** 2

    work = sum(0.5 * (net_power(a) + net_power(b)) * (b["t"] - a["t"]) for a, b in zip(win, win[1:]))
    dissipated = work - (stored(win[-1]) - stored(win[0]))
    total = sum(q.clutch_energy.values())
    assert total == pytest.approx(dissipated, rel=1e-3), (total, dissipated)


def test_shifts_found_from_lock_changes_in_a_csv(six_speed, upshift):
    stream, rows = upshift
    (t_start, a, b), = find_shifts(stream, six_speed)
    assert (a, b) == (3, 4)
    # a CSV has no pressures: the shift starts at the first change of lock state (F2 release)
    first_change = next(r["t"] for r in rows if r["locked_F2"] < 0.5)
    assert t_start == pytest.approx(first_change)
    down = read_run_csv(DATA / "downshift_4_3.ref.csv")
    assert [(x[1], x[2]) for x in find_shifts(down, six_speed)] == [(4, 3)]


def test_live_meter_equals_the_offline_metrics(six_speed, upshift):
    stream, rows = upshift
    meter = LiveShiftMeter(six_speed)
    names = list(six_speed.clutch_names)
    reports = []
    for r in rows:
        if abs(r["t"] - REQUEST_S) < 1e-9:
            assert meter.request(r["t"], 3, 4) is None
        locked = [r[f"locked_{c}"] > 0.5 for c in names]
        gear = six_speed.gear_of(i for i, v in enumerate(locked) if v)
        out = meter.add(r["t"], [r[f"omega_{i}"] for i in range(1, 9)],
                        [r[f"slip_{c}"] for c in names], [r[f"torque_{c}"] for c in names],
                        locked, r["load_torque"], gear)
        if out is not None:
            reports.append(out)
    offline = shift_quality(stream, six_speed, REQUEST_S, 3, 4)
    assert len(reports) == 1
    live = reports[0]
    assert live.shift_time == pytest.approx(offline.shift_time, abs=1e-12)
    for c in names:
        assert live.clutch_energy[c] == pytest.approx(offline.clutch_energy[c], rel=1e-12, abs=1e-9)
    for f in ("torque_dev_peak", "torque_dev_rms", "jerk_peak", "flare"):
        assert getattr(live, f) == pytest.approx(getattr(offline, f), rel=1e-6), f


def test_a_shift_that_never_ends_is_reported_not_completed(six_speed, upshift):
    stream, _ = upshift
    q = shift_quality(stream, six_speed, REQUEST_S, 3, 5)   # 5th is never reached
    assert not q.completed and np.isnan(q.shift_time)
    line = format_table([q], list(six_speed.clutch_names))[-1]
    assert "FAIL" in line and line.split()[0] == "3->5"


def test_reports_follow_the_requests(six_speed, upshift):
    stream, _ = upshift
    reports = shift_reports(stream, six_speed, requests=[(REQUEST_S, 3, 4)])
    assert len(reports) == 1 and reports[0].label == "3->4" and reports[0].completed
