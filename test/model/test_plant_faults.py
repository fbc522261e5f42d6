"""Faults in the plant (model/faults.py, model/fault_injection.py), against what each must do
to the physics: an on-coming element stuck off never takes torque and the input flares; an
off-going one stuck on ties the box up (the heat in the plates shows it); worn plates slip at
the torque their reduced capacity predicts; each sensor fault on the readings against a healthy
twin; faults starting inside a step; clearing gives the healthy plant back to the last bit;
bad requests named."""
import numpy as np
import pytest

from pgbox_sim.control.shift_control import ShiftController
from pgbox_sim.model.faults import KINDS, fault_from_dict
from pgbox_sim.model.powertrain import load_powertrain
from pgbox_sim.model.powertrain_sim import PowertrainSimulator
from pgbox_sim.model.validate import ConfigError
from pgbox_sim.testbench.suite_offline import example_params

DT = 1e-3


@pytest.fixture(scope="module")
def car():
    return load_powertrain("zf_8hp70_car")


def _hold(gb, gear, p=1.6e6):
    return [p if i in gb.gears[gear] and not gb.free_direction[i] else 0.0
            for i in range(gb.n_clutches)]


def _car_in(car, gear, turbine=250.0, pedal=0.35):
    gb = car.gearbox
    sim = PowertrainSimulator(car, DT)
    sim.set_inputs(pedal=pedal)
    sim.reset(gear, turbine, output_speed=turbine / gb.ratio(gear), setpoints=_hold(gb, gear))
    return sim


def _fault(car, **spec):
    return fault_from_dict(spec, car)


def _shift_3_4(car, fault=None, seconds=2.5):
    """A power-on 3->4 by the example controller; per step: t, gear, locked, torques, slips."""
    gb = car.gearbox
    sim = _car_in(car, 3)
    prm, _ = example_params("zf_8hp70_car")
    events = []
    ctl = ShiftController(gb, prm, on_event=lambda ev: events.append(ev.kind))
    if fault is not None:
        sim.faults.inject(fault)
    log = []
    for k in range(int(seconds / DT)):
        if k == 100:
            ctl.request(4)
        p = ctl.on_state(sim.t, sim.gear, sim.speeds[gb.input_index],
                         sim.speeds[gb.output_index], sim.slips, sim.locked)
        sim.step(p)
        log.append((sim.t, sim.gear, sim.locked, sim.torques, sim.slips))
    return sim, events, log


def _dissipated(log):
    """[J] in the friction elements: the integral of sum |T_i * slip_i|."""
    return sum(sum(abs(t * s) for t, s in zip(row[3], row[4])) for row in log) * DT


def test_an_on_coming_element_stuck_off_never_takes_torque_and_the_shift_fails(car):
    gb = car.gearbox
    d = gb.clutch_index("D")   # 3rd {B, C, E} -> 4th {B, D, E}: C off-going, D on-coming
    _, healthy_events, healthy = _shift_3_4(car)
    assert "done" in healthy_events and healthy[-1][1] == 4
    sim, events, log = _shift_3_4(car, _fault(car, kind="pressure_stuck", target="D",
                                              value=0.0))
    assert "failed" in events and "done" not in events
    assert not any(row[2][d] for row in log)                  # D never locks
    # and carries nothing but the drag of its open plates (the ATF's, docs/model.md sec. 9)
    drag = sim.drag(d)
    assert drag > 0.0
    assert all(abs(row[3][d] - drag * row[4][d]) <= 1e-3 * abs(row[3][d]) + 1e-12
               for row in log)
    assert all(row[1] != 4 for row in log)
    assert sim.actuators.pressures[sim.actuators.index.index(d)] == 0.0


def test_an_off_going_element_stuck_on_ties_the_box_up_and_heats_the_plates(car):
    gb = car.gearbox
    _, _, healthy = _shift_3_4(car)
    _, events, log = _shift_3_4(car, _fault(car, kind="pressure_stuck", target="C",
                                            value=1.6e6))
    c, d = gb.clutch_index("C"), gb.clutch_index("D")
    # both carry torque at once in the slipping phase: a tie-up, which turns the engine's
    # power into heat in the plates (the shift's healthy handover dissipates a fraction)
    both = [row for row in log if abs(row[3][c]) > 10.0 and abs(row[3][d]) > 10.0
            and not row[2][d]]
    assert len(both) > 50
    assert _dissipated(log) > 3.0 * _dissipated(healthy), (_dissipated(log), _dissipated(healthy))


def test_worn_plates_slip_at_the_torque_their_reduced_capacity_predicts(car):
    gb = car.gearbox
    b = gb.clutch_index("B")
    probe = _car_in(car, 3, pedal=0.6)
    for _ in range(200):
        probe.step(_hold(gb, 3))
    reaction = abs(probe.torques[b])
    capacity = probe.capacities[b]   # c_F * mu_s * p, from the pressure the plates see
    assert capacity == pytest.approx(float(gb.c_F[b]) * gb.friction.mu_static *
                                     probe.sim.pressures[b], rel=1e-12)
    critical = reaction / capacity   # the factor at which the capacity equals the reaction
    assert 0.0 < critical < 1.0
    for factor, slips in ((0.97 * critical, True), (1.03 * critical, False)):
        sim = _car_in(car, 3, pedal=0.6)
        for _ in range(200):
            sim.step(_hold(gb, 3))
        sim.faults.inject(_fault(car, kind="capacity_loss", target="B", value=factor))
        unlocked = []
        for _ in range(300):
            sim.step(_hold(gb, 3))
            unlocked.append(not sim.locked[b])
        assert any(unlocked) == slips, (factor, critical)
        assert sim.capacities[b] == pytest.approx(factor * float(gb.c_F[b]) *
                                                  gb.friction.mu_static * sim.sim.pressures[b],
                                                  rel=1e-12)


def _sensor_run(car, fault, seconds=1.0, start=0.3):
    """Readings of the output sensor, each window, with `fault` from `start` and without."""
    runs = []
    for f in (None, fault):
        sim = _car_in(car, 3)
        if f is not None:
            sim.faults.inject(_fault(car, at=start, **f))
        sensor, readings, last = sim.sensors["output"], [], None
        for _ in range(int(seconds / DT)):
            sim.step(_hold(car.gearbox, 3))
            if sensor.t_reading != last:
                readings.append((sensor.t_reading, sensor.reading))
                last = sensor.t_reading
        runs.append(np.array(readings))
    healthy, faulty = runs
    assert np.array_equal(healthy[:, 0], faulty[:, 0])
    before = healthy[:, 0] < start + 1e-9   # a reading at `start` ends a step begun before it
    np.testing.assert_array_equal(faulty[before, 1], healthy[before, 1])   # untouched before
    return healthy[~before, 1], faulty[~before, 1], faulty[before, 1]


def test_each_sensor_fault_on_the_readings_against_a_healthy_twin(car):
    true, read, before = _sensor_run(car, dict(kind="sensor_dropout", target="output"))
    assert (read == 0.0).all() and (true > 10.0).all()
    true, read, before = _sensor_run(car, dict(kind="sensor_frozen", target="output"))
    assert (read == before[-1]).all() and np.ptp(true) > 0.1
    true, read, _ = _sensor_run(car, dict(kind="sensor_offset", target="output", value=5.0))
    np.testing.assert_array_equal(read, true + 5.0)
    true, read, _ = _sensor_run(car, dict(kind="sensor_noise", target="output", value=2.0,
                                          seed=11))
    assert 1.6 < np.std(read - true) < 2.4 and abs(np.mean(read - true)) < 0.6
    again, read_again, _ = _sensor_run(car, dict(kind="sensor_noise", target="output",
                                                 value=2.0, seed=11))
    np.testing.assert_array_equal(read_again, read)           # seeded: the same noise
    # 3 of the output wheel's 30 teeth gone: it counts 27 a revolution, reads 10 % low
    true, read, _ = _sensor_run(car, dict(kind="sensor_teeth_lost", target="output", value=3),
                                seconds=2.0)
    assert np.mean(read) / np.mean(true) == pytest.approx(27 / 30, abs=0.02)


def test_valve_and_fill_faults_on_one_element_against_their_definitions(car):
    gb = car.gearbox
    e = gb.clutch_index("E")
    data = car.actuators["E"]

    def settled(fault, command=1.0e6, steps=400):
        sim = _car_in(car, 3)
        sim.faults.inject(_fault(car, target="E", **fault))
        sp = _hold(gb, 3)
        sp[e] = command
        for _ in range(steps):
            sim.step(sp)
        j = sim.actuators.index.index(e)
        return sim.actuators.pressures[j], sim.actuators.clamp_pressures()[j], sim
    p, clamp, _ = settled(dict(kind="pressure_gain", value=0.5))
    assert p == pytest.approx(0.5e6, rel=1e-6)
    p, clamp, _ = settled(dict(kind="pressure_offset", value=-0.2e6))
    assert p == pytest.approx(0.8e6, rel=1e-6)
    p, clamp, _ = settled(dict(kind="pressure_stuck", value=0.3e6), command=1.6e6)
    assert p == pytest.approx(0.3e6, rel=1e-6)
    p, clamp, _ = settled(dict(kind="kiss_point_shift", value=0.1e6))
    assert clamp == pytest.approx(p - data.spring_pressure - 0.1e6, rel=1e-9)
    p, clamp, sim = settled(dict(kind="no_response"), command=0.0)   # released: it holds
    assert p == pytest.approx(1.6e6) and sim.locked[e]


def test_a_slow_fill_takes_its_volume_over_the_reduced_flow(car):
    gb = car.gearbox
    d = gb.clutch_index("D")   # empty in 3rd
    data = car.actuators["D"]
    times = []
    for fault in (None, dict(kind="fill_slow", target="D", value=0.25)):
        sim = _car_in(car, 3)
        if fault:
            sim.faults.inject(_fault(car, **fault))
        sp = _hold(gb, 3)
        sp[d] = 0.3e6
        j = sim.actuators.index.index(d)
        k = 0
        while sim.actuators.fills[j] < 1.0:
            sim.step(sp)
            k += 1
        times.append(k * DT)
    flow = min(data.max_fill_flow, data.fill_flow_gain * 0.3e6)
    assert times[0] == pytest.approx(data.dead_time + data.fill_volume / flow, abs=1.5 * DT)
    assert times[1] == pytest.approx(data.dead_time + data.fill_volume / (0.25 * flow),
                                     abs=1.5 * DT)


def test_the_lock_up_clutch_stuck_open_or_closed(car):
    gb = car.gearbox
    tcc = gb.clutch_index("TCC")
    for kind, command, locked in (("tcc_stuck_open", 1.2e6, False),
                                  ("tcc_stuck_closed", 0.0, True)):
        sim = _car_in(car, 5, turbine=300.0, pedal=0.2)
        sim.faults.inject(_fault(car, kind=kind))
        sp = _hold(gb, 5)
        sp[tcc] = command
        for _ in range(1500):
            sim.step(sp)
        assert sim.locked[tcc] == locked, kind
        assert (abs(sim.engine_speed - sim.turbine_speed) < 1e-6) == locked


def test_torque_reduction_ignored_or_delayed(car):
    gb = car.gearbox
    seen = {}
    for fault in (None, dict(kind="torque_reduction_ignored"),
                  dict(kind="torque_reduction_delayed", value=0.1)):
        sim = _car_in(car, 3, pedal=0.6)
        if fault:
            sim.faults.inject(_fault(car, **fault))
        reduction = []
        for k in range(400):
            sim.set_inputs(torque_reduction=150.0 if k >= 100 else 0.0)
            sim.step(_hold(gb, 3))
            reduction.append(sim.engine.reduction)
        seen[fault and fault["kind"]] = np.array(reduction)
    healthy = seen[None]
    assert healthy[150] > 100.0
    assert (seen["torque_reduction_ignored"] == 0.0).all()
    delayed = seen["torque_reduction_delayed"]
    assert (delayed[:199] == 0.0).all() and delayed[250] > 100.0
    np.testing.assert_allclose(delayed[200:300], healthy[100:200], rtol=1e-12)


def test_a_fault_starting_inside_a_step_acts_from_the_next_step_start(car):
    sim = _car_in(car, 3)
    sim.faults.inject(_fault(car, kind="sensor_offset", target="output", value=1.0,
                             at=0.1005, **{"for": 0.0105}))
    seen = []
    for _ in range(130):
        start = sim.t
        sim.step(_hold(car.gearbox, 3))
        seen.append((round(start, 6), bool(sim.faults.labels)))
    on = [t for t, active in seen if active]
    # in force in the steps that start in [at, at + for): 0.101 .. 0.110
    assert on[0] == pytest.approx(0.101) and on[-1] == pytest.approx(0.110) and len(on) == 10
    assert sim.faults.labels == [] and sim.faults.injected == []   # ended and forgotten


def test_clearing_gives_the_healthy_plant_back_to_the_last_bit(car):
    gb = car.gearbox
    b = gb.clutch_index("B")
    runs = []
    for faulty in (False, True):
        sim = _car_in(car, 3)
        trace = []
        for k in range(600):
            if faulty and k == 100:   # worn plates that still hold, and a sensor offset
                sim.faults.inject(_fault(car, kind="capacity_loss", target="B", value=0.95))
                sim.faults.inject(_fault(car, kind="sensor_offset", target="turbine",
                                         value=3.0))
            if faulty and k == 300:
                assert sim.faults.clear() == 2
            sim.step(_hold(gb, 3))
            trace.append(sim.speeds + sim.torques + sim.pressures +
                         [sim.sensors["turbine"].reading, sim.capacities[b]])
        runs.append(np.array(trace))
    healthy, faulty = runs
    np.testing.assert_array_equal(faulty[:, :-2], healthy[:, :-2])   # nothing slipped
    np.testing.assert_array_equal(faulty[310:], healthy[310:])         # all back, sensors too
    assert (faulty[150:300, -1] < healthy[150:300, -1]).all()         # the capacity was down
    assert sim.sim.capacity_factor(b) == 1.0


@pytest.mark.parametrize("spec, words", [
    (dict(kind="pressure_melted", target="A"), ["fault.kind", "pressure_melted"]),
    (dict(kind="pressure_stuck", target="F9", value=0.0), ["fault.target", "F9", "A, B"]),
    (dict(kind="pressure_stuck", target="BRAKE", value=0.0), ["fault.target", "BRAKE"]),
    (dict(kind="pressure_stuck", target="A"), ["fault.value", "needs a value"]),
    (dict(kind="pressure_gain", target="A", value=-1.0), ["fault.value", ">= 0", "-1"]),
    (dict(kind="capacity_loss", target="A", value=1.5), ["fault.value", "0..1", "1.5"]),
    (dict(kind="no_response", target="A", value=1.0), ["fault.value", "no value"]),
    (dict(kind="sensor_noise", target="wheel", value=1.0), ["fault.target", "wheel"]),
    (dict(kind="sensor_teeth_lost", target="output", value=30), ["fault.value", "30"]),
    (dict(kind="sensor_teeth_lost", target="output", value=2.5), ["fault.value", "2.5"]),
    (dict(kind="kiss_point_shift", target="A", value=-1e7), ["fault.value", "kiss point"]),
    (dict(kind="commands_lost", target="gear_request"), ["fault.target", "gear_request"]),
    (dict(kind="commands_delayed", target=["clutch_pressures"]), ["fault.value", "[s]"]),
    (dict(kind="tcc_stuck_open", target="TCC"), ["fault.target", "no target"]),
    (dict(kind="sensor_offset", target="output", value="lots"), ["fault.value", "lots"]),
    (dict(kind="sensor_offset", target="output", value=1.0, at=-1.0), ["fault.at", "-1"]),
    (dict(kind="sensor_offset", target="output", value=1.0, color="red"), ["fault", "color"]),
])
def test_bad_faults_name_the_field_and_the_value(car, spec, words):
    with pytest.raises(ConfigError) as err:
        fault_from_dict(spec, car)
    assert all(w in str(err.value) for w in words), str(err.value)


def test_faults_a_bare_gearbox_cannot_have_are_refused_and_its_valves_still_fail():
    box = load_powertrain("six_speed")
    with pytest.raises(ConfigError, match="F2"):
        fault_from_dict(dict(kind="fill_slow", target="F2", value=0.5), box)
    with pytest.raises(ConfigError, match="lock-up"):
        fault_from_dict(dict(kind="tcc_stuck_open"), box)
    gb = box.gearbox
    sim = PowertrainSimulator(box, DT)
    hold = [1.0e6 if i in gb.gears[3] else 0.0 for i in range(gb.n_clutches)]
    sim.reset(3, 150.0, setpoints=hold, load_torque=300.0)
    f2 = gb.clutch_index("F2")
    sim.faults.inject(fault_from_dict(dict(kind="pressure_gain", target="F2", value=0.25), box))
    sim.step(hold, None, 300.0)
    assert sim.pressures[f2] == pytest.approx(0.25e6) and sim.setpoints[f2] == 1.0e6


def test_every_kind_is_documented():
    from pathlib import Path
    text = (Path(__file__).resolve().parents[2] / "docs" / "faults.md").read_text()
    assert [kind for kind in KINDS if f"`{kind}`" not in text] == []


def test_a_scenario_file_takes_faults_and_its_run_shows_them():
    from pgbox_sim.model.run import run_scenario
    from pgbox_sim.model.scenario import scenario_from_dict
    base = {"duration": 1.0, "dt": 1e-3, "initial": {"gear": 3, "input_speed": 150.0},
            "load_torque": 300.0, "input_torque": {"type": "constant", "value": 200.0},
            "pressures": {"F2": [[0.0, 1.0e6]], "F4": [[0.0, 1.0e6]]}}
    healthy = run_scenario(scenario_from_dict(base))
    worn = run_scenario(scenario_from_dict(dict(base, faults=[
        {"kind": "capacity_loss", "target": "F2", "value": 0.001, "at": 0.5}])))
    assert healthy.events == [] and healthy.columns == worn.columns
    (t, clutch, event, torque, capacity) = worn.events[0][:5]
    box = load_powertrain("six_speed").gearbox
    assert (t, clutch, event) == (pytest.approx(0.5), "F2", "unlock")
    assert capacity == pytest.approx(0.001 * float(box.c_F[1]) * box.friction.mu_static * 1e6)
    k = int(round(0.5 / 1e-3))
    np.testing.assert_array_equal(worn.data[:k], healthy.data[:k])   # untouched before
    with pytest.raises(ConfigError, match=r"faults\[0\]\.target: 'F9'"):
        scenario_from_dict(dict(base, faults=[{"kind": "capacity_loss", "target": "F9",
                                               "value": 0.5}]))
