"""The example controller's anti-shuffle (docs/controller.md) on the car with its driveline,
the demo's drive offline (benchmarks/testbench/bench_feel.py): the lock-up held through upshifts, the damping
through the torque request one-sided and only in its window, and the driveline's ringing after
the power-on upshifts smaller with it than without."""
import numpy as np
import pytest

from pgbox_sim.control.shift_control import ShiftController, run_closed_loop
from pgbox_sim.control.shift_plan import ShiftParams
from pgbox_sim.model.powertrain import load_powertrain
from pgbox_sim.model.powertrain_sim import PowertrainSimulator
from benchmarks.testbench.bench_feel import PLANT, demo_drive
from pgbox_sim.testbench.suite_offline import example_params
from pgbox_sim.testbench.verdicts import power_on, shift_direction


@pytest.fixture(scope="module")
def drives():
    # the drive's first 20 s: its upshifts to 8th and the kick-down's 5->8
    return {label: demo_drive(params, extra, duration=20.0) for label, params, extra in (
        ("released", "zf_8hp70_car", {}),
        ("held", PLANT, {"anti_shuffle_gain": 0.0}),
        ("damped", PLANT, {}))}


def upshifts(record, gb):
    """The power-on upshifts from 3rd on (where the lock-up is closed before them)."""
    return [s for s in record["shifts"] if shift_direction(s, gb) == "up" and s.from_gear >= 3
            and power_on(record, s, gb)]


def test_off_by_default():
    prm = ShiftParams()
    assert prm.anti_shuffle_gain == 0.0 and prm.tcc_hold_in_upshifts == 0.0


def test_the_lock_up_is_held_through_upshifts_only_where_asked(drives):
    for label in ("released", "held"):
        record, gb = drives[label]
        tcc = record["locked_TCC"]
        t = np.asarray(record["t"])
        chosen = upshifts(record, gb)
        assert len(chosen) >= 4
        for s in chosen:
            during = (t >= s.request_time) & (t <= s.request_time + s.shift_time)
            assert tcc[during].min() == (1.0 if label == "held" else 0.0), (label, s.label)


def test_with_the_damping_the_driveline_rings_less(drives):
    (held, gb), (damped, _) = drives["held"], drives["damped"]
    a, b = upshifts(held, gb), upshifts(damped, gb)
    assert [s.label for s in a] == [s.label for s in b]
    amp_a = np.array([s.shuffle_amplitude for s in a])
    amp_b = np.array([s.shuffle_amplitude for s in b])
    # (measured: 0.79x the median; 3->4 30 % less; 4->5 and 5->6 some 10 % more:
    # docs/measured.md)
    assert np.median(amp_b) < 0.9 * np.median(amp_a), (amp_a, amp_b)
    first = [s.label for s in a].index("3->4")
    assert amp_b[first] < 0.8 * amp_a[first], (amp_a, amp_b)


def test_the_damping_is_one_sided_acts_after_the_lock_and_ends_with_its_window():
    """The controller in the loop on the car, in 3rd at 15 m/s, pedal 40 %: the reduction it
    asks after each power-on upshift's lock (its inertia phase over) is never negative, is
    there with the lock-up held closed, and is gone anti_shuffle_time after the lock."""
    car = load_powertrain(PLANT)
    gb = car.gearbox
    params, schedule = example_params(PLANT)
    ps = PowertrainSimulator(car, 1e-3)
    hold = [params.holding_pressure if i in gb.gears[3] else 0.0 for i in range(gb.n_clutches)]
    ps.set_inputs(pedal=0.4)
    w_out = 15.0 * car.vehicle.final_drive / car.vehicle.wheel_radius
    ps.reset(3, w_out * gb.ratio(3), output_speed=w_out, setpoints=hold, tcc_locked=True)
    ctl = ShiftController(gb, params, schedule=schedule)
    log = []

    def driver(t):
        log.append((t, ctl.phase, ctl.torque_reduction, ctl.shift is not None,
                    ps.locked[gb.clutch_index("TCC")]))
        return dict(pedal=0.4)
    run_closed_loop(ps, ctl, [], 12.0, driver=driver)
    t, phase, reduction, shifting, tcc = (np.array(c) for c in zip(*log))
    assert reduction.min() >= 0.0
    done = [e for e in ctl.events if e.kind == "done" and e.to_gear > e.from_gear >= 3]
    assert len(done) >= 2
    locks = [t[k] for k in range(1, len(t)) if phase[k - 1] == "inertia" and phase[k] != "inertia"]
    assert len(locks) >= len(done)
    # the first shift, asked at the start, came before the controller had closed the lock-up
    locks = locks[1:]
    assert len(locks) >= 1
    damped = 0
    for lock in locks:
        window = (t > lock + 0.01) & (t < lock + params.anti_shuffle_time)
        assert tcc[window].all(), (lock, [(e.t, e.kind, e.message) for e in ctl.events])
        damped += int((reduction[window] > 0.0).any())
        later = (t > lock + params.anti_shuffle_time + 0.01) & (t < lock + params.anti_shuffle_time
                                                                + 0.2) & ~shifting
        assert (reduction[later] == 0.0).all()
    assert damped == len(locks)


def test_the_rigid_cars_calibration_rings_most(drives):
    medians = {label: np.median([s.shuffle_amplitude for s in upshifts(*drives[label])])
               for label in drives}
    assert medians["released"] > medians["held"] > medians["damped"]
