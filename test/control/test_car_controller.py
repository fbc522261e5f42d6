"""The example controller on the 8HP70 car (engine, converter, hydraulics, vehicle), offline in
closed loop: the schedule's upshifts in order, lock-up only where it belongs and released for
every shift, the fast-fill pulse, torque reduction in power-on upshifts, a kick-down."""
import numpy as np
import pytest
import yaml

from conftest import CONFIG
from pgbox_sim.control.shift_control import ShiftController, run_closed_loop
from pgbox_sim.control.shift_plan import ShiftParams
from pgbox_sim.control.shift_schedule import load_schedule, schedule_from_dict, schedule_path
from pgbox_sim.model.powertrain import load_powertrain
from pgbox_sim.model.powertrain_sim import PowertrainSimulator
from pgbox_sim.model.validate import ConfigError

PARAMS = CONFIG / "params" / "zf_8hp70_car" / "shift_controller.yaml"


@pytest.fixture(scope="module")
def car():
    return load_powertrain("zf_8hp70_car")


def car_params():
    values = yaml.safe_load(PARAMS.read_text())["/**/shift_controller"]["ros__parameters"]
    return ShiftParams(**{k: float(v) for k, v in values.items()
                          if k in ShiftParams.__dataclass_fields__})


@pytest.fixture(scope="module")
def schedule():
    return load_schedule(schedule_path("zf_8hp70"))


def test_schedule_lines_hysteresis_and_kick_down(schedule):
    assert schedule.top == 8
    v_up = schedule.upshift_speed(2, 0.3)
    assert schedule.target(2, v_up + 0.1, 0.3) == 3
    assert schedule.target(3, v_up - 0.1, 0.3) == 3         # inside the hysteresis: stays
    assert schedule.target(3, 0.59 * v_up, 0.3) == 2
    # full pedal at 20 m/s in 8th: down to the lowest gear whose line it is under, 3 at most
    assert schedule.target(8, 20.0, 1.0) == 4
    assert schedule.target(8, 20.0, 1.0, max_skip=3) == 5
    assert schedule.target(8, 20.0, 0.0) == 8


def test_schedule_lines_interpolate_as_numpy_to_the_last_bit(schedule):
    rng = np.random.default_rng(7)
    pedals = np.concatenate([rng.uniform(-0.2, 1.2, 20000), schedule.pedal,
                             np.nextafter(schedule.pedal, 2.0), np.nextafter(schedule.pedal, -1.0)])
    for gear, speeds in schedule.upshift.items():
        ours = [schedule.upshift_speed(gear, float(x)) for x in pedals]
        assert ours == [float(np.interp(x, schedule.pedal, speeds)) for x in pedals], gear


def _lines(schedule, gear, v, pedal, max_skip=0):
    """The gear the lines ask for, from their definition (up while above the upshift line,
    else down while below the downshift line, `max_skip` at most)."""
    limit, want = max_skip or schedule.top, gear
    while want < schedule.top and v > schedule.upshift_speed(want, pedal) and \
            want - gear < limit:
        want += 1
    if want != gear:
        return want
    while want > 1 and v < schedule.downshift_speed(want - 1, pedal) and gear - want < limit:
        want -= 1
    return want


def test_schedule_bands_kept_give_the_lines_answers():
    """target() keeps each gear's band at a pedal (read every state); at speeds on, just
    inside and just outside every line, and again once the bands are kept, its answers are
    the lines'."""
    schedule = load_schedule(schedule_path("zf_8hp70"))
    for pedal in (0.0, 0.3, 0.45, 1.0):
        speeds = [0.0, 60.0]
        for gear in schedule.upshift:
            for v in (schedule.upshift_speed(gear, pedal), schedule.downshift_speed(gear, pedal)):
                speeds += [v, np.nextafter(v, 0.0), np.nextafter(v, 99.0)]
        for _ in range(2):   # the bands made, then kept
            for gear in range(1, schedule.top + 1):
                for v in speeds:
                    for skip in (0, 1, 3):
                        assert schedule.target(gear, float(v), pedal, skip) == _lines(
                            schedule, gear, float(v), pedal, skip), (gear, v, pedal, skip)
    assert len(schedule._bands) == 4 * schedule.top


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.update(downshift_fraction=1.2), ["downshift_fraction", "1.2"]),
    (lambda d: d["upshift"].update({3: [1.0, 2.0, 3.0, 4.0]}), ["upshift.3", "above"]),
    (lambda d: d["upshift"].update({9: [90.0, 91.0, 92.0, 93.0]}), ["upshift", "gaps"]),
    (lambda d: d["upshift"].update({2: [5.0, 7.0]}), ["upshift.2"]),
    (lambda d: d.update(pedal=[0.0, 0.6, 0.3, 1.0]), ["pedal"]),
])
def test_bad_schedules_name_the_field(edit, words):
    data = yaml.safe_load((CONFIG / "schedules" / "zf_8hp70.yaml").read_text())
    edit(data)
    with pytest.raises(ConfigError) as err:
        schedule_from_dict(data)
    assert all(w in str(err.value) for w in words), str(err.value)


def drive(car, schedule, driver, duration, start_gear=1, v0=0.0):
    gb = car.gearbox
    params = car_params()
    ps = PowertrainSimulator(car, 1e-3)
    hold = [params.holding_pressure if i in gb.gears[start_gear] else 0.0
            for i in range(gb.n_clutches)]
    ps.set_inputs(**driver(0.0))
    w_out = v0 * car.vehicle.final_drive / car.vehicle.wheel_radius
    ps.reset(start_gear, w_out * gb.ratio(start_gear), output_speed=w_out,
             engine_speed=78.5 if v0 == 0.0 else None, setpoints=hold)
    ctl = ShiftController(gb, params, schedule=schedule)
    log = []

    def logged(t):
        log.append((t, ps.gear, ctl.phase, ctl.torque_reduction, ps.engine.reduction,
                    list(ps.setpoints), ps.vehicle_speed, ps.locked[gb.clutch_index("TCC")]))
        return driver(t)
    run_closed_loop(ps, ctl, [], duration, driver=logged)
    return ps, ctl, log


def test_a_launch_at_40_percent_pedal_upshifts_by_the_schedule_and_locks_up(car, schedule):
    gb = car.gearbox
    ps, ctl, log = drive(car, schedule, lambda t: dict(pedal=0.4 * (t > 0.5), brake=1.0 * (t < 0.4)),
                         22.0)
    done = [(e.from_gear, e.to_gear) for e in ctl.events if e.kind == "done"]
    assert done[:5] == [(1, 2), (2, 3), (3, 4), (4, 5), (5, 6)], [e.message for e in ctl.events]
    assert not [e for e in ctl.events if e.kind in ("failed", "refused")]
    tcc = gb.clutch_index("TCC")
    for t, gear, phase, _, _, sp, v, tcc_locked in log:
        if phase != "idle":
            assert sp[tcc] == 0.0                       # released for every shift
        if tcc_locked:
            assert gear is not None and gear >= 3 and v > 9.0 - 1e-9
    assert log[-1][7] and ps.engine_speed == pytest.approx(ps.turbine_speed)   # locked up
    assert any(entry[7] for entry in log if entry[1] == 3)                     # from 3rd on


def test_fast_fill_pulse_then_just_above_the_kiss_point(car, schedule):
    gb, params = car.gearbox, car_params()
    ps, ctl, log = drive(car, schedule, lambda t: dict(pedal=0.4 * (t > 0.5)), 4.0)
    accept = next(e for e in ctl.events if e.kind == "accepted" and e.to_gear == 2)
    E = gb.clutch_index("E")     # on-coming in 1->2
    # the log holds, at each t, the setpoints of the step that ended there (commanded a step
    # before)
    commands = [(t - 1e-3 - accept.t, sp[E]) for t, _, _, _, _, sp, _, _ in log
                if accept.t < t <= accept.t + params.fill_time]
    pulse = [p for tau, p in commands if tau < params.fast_fill_time - 1e-9]
    hold = [p for tau, p in commands if tau > params.fast_fill_time + 1e-9]
    assert pulse and all(p == params.fast_fill_pressure for p in pulse)
    assert hold and all(p == params.fill_pressure for p in hold)
    assert params.fill_pressure > car.actuators["E"].spring_pressure


def test_torque_reduction_in_the_inertia_phase_of_power_on_upshifts(car, schedule):
    ps, ctl, log = drive(car, schedule, lambda t: dict(pedal=0.5 * (t > 0.5)), 6.0)
    reducing = [e for e in log if e[3] > 0.0]
    assert reducing and all(e[2] == "inertia" for e in reducing)
    assert max(e[4] for e in log) > 0.5 * max(e[3] for e in log)   # the engine follows (20 ms)
    assert all(e[3] == 0.0 for e in log if e[2] in ("idle", "fill", "torque"))


def test_kick_down_at_full_pedal(car, schedule):
    ps, ctl, log = drive(car, schedule, lambda t: dict(pedal=0.1 if t < 1.0 else 1.0), 3.0,
                         start_gear=8, v0=25.0)
    shifts = [(e.from_gear, e.to_gear) for e in ctl.events if e.kind == "done"]
    assert shifts and shifts[0][0] == 8 and shifts[0][1] < 7          # more than one gear
    assert 8 - shifts[0][1] <= 3                                     # at most max_skip
    accept = next(e for e in ctl.events if e.kind == "accepted")
    assert accept.t == pytest.approx(1.0, abs=0.01)
