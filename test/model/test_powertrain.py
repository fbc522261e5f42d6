"""The powertrain plant against physics: converter stall, a coast-down against its closed form,
hydraulic fill time and lag, the idle governor, torque reduction, the fuel cut, the energy
balance with converter, clutch and road losses, and a powertrain without parts equal to its
gearbox to the last bit."""
import copy
import math

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from pgbox_sim.model.gearbox_file import load_gearbox
from pgbox_sim.model.hydraulics import Actuator, ActuatorData
from pgbox_sim.model.powertrain import load_powertrain, powertrain_from_dict
from pgbox_sim.model.powertrain_sim import PowertrainSimulator
from pgbox_sim.model.run import run_scenario
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.model.simulator import GearboxSimulator
from pgbox_sim.model.validate import ConfigError

CAR = CONFIG / "powertrains" / "zf_8hp70_car.yaml"


@pytest.fixture(scope="module")
def car():
    return load_powertrain(CAR)


def car_dict():
    return yaml.safe_load(CAR.read_text())


@pytest.fixture(scope="module")
def car_without_temperatures():
    """The car without its thermal section: no drag of the open elements, which the closed
    forms of the converter's stall and the rev limit leave out."""
    data = car_dict()
    del data["thermal"], data["sensors"]["atf_temperature"]
    return powertrain_from_dict(data, base_dir=CAR.parent)


def holding(gb, gear, p=1.0e6):
    return [p if i in gb.gears[gear] and not gb.free_direction[i] else 0.0
            for i in range(gb.n_clutches)]


def test_without_parts_the_powertrain_is_its_gearbox_to_the_last_bit():
    pt = load_powertrain("six_speed")
    assert not pt.has_parts and pt.gearbox is pt.base
    scenario = load_scenario(CONFIG / "scenarios" / "six_speed" / "upshift_3_4.yaml")
    reference = run_scenario(scenario)
    ps = PowertrainSimulator(pt, scenario.dt)
    times = scenario.dt * np.arange(scenario.n_steps + 1)
    rows = scenario.pressures.at(times).tolist()
    ps.reset(scenario.gear, scenario.input_speed, setpoints=rows[0],
             load_torque=scenario.load_torque)
    speeds = [ps.speeds]
    for k in range(1, scenario.n_steps + 1):
        ps.step(rows[k], None, scenario.load_torque)
        speeds.append(ps.speeds)
    w_ref = np.column_stack([reference.column(f"omega_{j}") for j in range(1, 9)])
    assert np.max(np.abs(np.array(speeds) - w_ref)) <= 1e-12
    assert [e[1:3] for e in ps.events] == [e[1:3] for e in reference.events]


def test_the_parts_join_the_model_as_members_and_elements(car):
    gb, base = car.gearbox, car.base
    assert gb.inertia_names == base.inertia_names + ("engine",)
    assert gb.clutch_names == base.clutch_names + ("TCC", "BRAKE")
    for g in base.gears:                                               # ratios of the gearbox
        assert gb.ratio(g) == pytest.approx(base.ratio(g), rel=1e-12) if base.ratio(g) else \
            gb.ratio(g) is None
    reflected = 1800.0 * 0.33 ** 2 / 3.15 ** 2
    assert gb.inertia[gb.output_index] == pytest.approx(base.inertia[base.output_index]
                                                        + reflected)
    assert gb.gear_of([0, 1, 2, 5]) == 1        # TCC locked beside 1st: still 1st


def test_converter_stall_settles_where_full_load_meets_the_pump(car_without_temperatures):
    """Brake held, 1st engaged, full pedal: the turbine stays at rest; the engine settles where
    its full-load torque equals the pump torque (w/K(0))^2, and the turbine torque, through
    1st, is what the brake holds."""
    car = car_without_temperatures
    gb = car.gearbox
    ps = PowertrainSimulator(car, 1e-3)
    line = holding(gb, 1, 2.0e6)   # launch line pressure: the converter doubles the torque
    ps.reset(1, 0.0, output_speed=0.0, engine_speed=80.0, setpoints=line)
    ps.set_inputs(pedal=1.0, brake=1.0)
    for _ in range(3000):
        ps.step(line)
    w_e = ps.engine_speed
    assert abs(ps.turbine_speed) < 1e-9 and ps.locked[ps.brake_index]
    # independent: solve T_full(w) = (w / K(0))^2 by bisection on the file's tables
    K0 = 8.7
    full = car.engine.full_load
    lo, hi = 100.0, 600.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if full(mid) > (mid / K0) ** 2 else (lo, mid)
    assert w_e == pytest.approx(lo, rel=1e-4)
    t_pump, t_turbine = ps.external_torques
    assert t_pump == pytest.approx((w_e / K0) ** 2, rel=1e-9)
    assert t_turbine == pytest.approx(2.0 * t_pump, rel=1e-9)           # TR(0) = 2.0
    brake = ps.torques[ps.brake_index]
    assert brake == pytest.approx(t_turbine * gb.ratio(1), rel=1e-3)    # held through 1st


def test_coast_down_on_a_flat_road_matches_the_closed_form():
    """Only a vehicle around the 8HP70, in neutral, no input torque: rolling resistance and
    drag slow the car as m_e dv/dt = -(A + B v^2), whose solution is a tangent."""
    data = {k: v for k, v in car_dict().items() if k in ("name", "gearbox", "vehicle")}
    pt = powertrain_from_dict(data, base_dir=CAR.parent)
    gb, veh = pt.gearbox, pt.vehicle
    ps = PowertrainSimulator(pt, 1e-3)
    v0 = 30.0
    ps.reset(0, 0.0, output_speed=v0 * veh.final_drive / veh.wheel_radius,
             setpoints=holding(gb, 0), input_torque=0.0)
    t_end, vs = 20.0, []
    for _ in range(int(t_end / 1e-3)):
        ps.step(holding(gb, 0), 0.0)
        vs.append(ps.vehicle_speed)
    # the output's effective inertia in neutral, from the mass matrix (free members move too)
    S_out = gb.S[gb.output_index]
    j_eff = 1.0 / (S_out @ np.linalg.inv(gb.M) @ S_out)
    m_e = j_eff * veh.efficiency * veh.final_drive ** 2 / veh.wheel_radius ** 2
    A = veh.rolling_resistance * veh.mass * 9.81
    B = 0.5 * veh.air_density * veh.cd_a
    t = 1e-3 * np.arange(1, len(vs) + 1)
    c = math.sqrt(A / B)
    exact = c * np.tan(np.arctan(v0 / c) - t * math.sqrt(A * B) / m_e)
    assert np.max(np.abs(np.array(vs) - exact)) < 2e-3 * v0     # s(v) ~ 1 above 1 m/s
    assert vs[-1] < 0.92 * v0


def test_fill_time_is_volume_over_flow_and_the_lag_its_exponential():
    d = ActuatorData(fill_volume=2e-5, fill_flow_gain=1e-9, max_fill_flow=4e-4,
                     time_constant=0.02, dead_time=0.005, spring_pressure=0.08e6,
                     return_time=0.05)
    dt, sp = 1e-3, 0.3e6
    act = Actuator(d, dt)
    flow = min(d.max_fill_flow, d.fill_flow_gain * sp)
    t_fill = d.dead_time + d.fill_volume / flow          # 5 ms + 66.7 ms
    clamp, p, fill = [], [], []
    for _ in range(300):
        clamp.append(act.advance(sp))
        p.append(act.pressure)
        fill.append(act.fill)
    t = dt * np.arange(1, 301)
    filling = t < t_fill - 1e-12
    assert np.all(np.array(clamp)[filling] == 0.0)         # no torque during the fill
    np.testing.assert_allclose(np.array(fill)[filling], (t[filling] - d.dead_time).clip(0)
                               * flow / d.fill_volume, atol=1e-12)
    after = ~filling
    expected = sp * (1.0 - np.exp(-(t[after] - t_fill) / d.time_constant))
    np.testing.assert_allclose(np.array(p)[after], expected, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(np.array(clamp)[after], np.maximum(0.0, expected - 0.08e6),
                               rtol=1e-9, atol=1e-6)
    # released below the kiss point: the piston strokes back, the next apply fills again
    for _ in range(200):
        act.advance(0.0)
    assert act.fill == 0.0 and act.pressure == 0.0
    assert act.advance(sp) == 0.0 and act.fill == 0.0       # the dead time first


def test_idle_governor_holds_idle_against_the_converter_in_drive(car):
    gb = car.gearbox
    ps = PowertrainSimulator(car, 1e-3)
    ps.reset(1, 0.0, output_speed=0.0, engine_speed=100.0, setpoints=holding(gb, 1))
    ps.set_inputs(pedal=0.0, brake=1.0)
    for _ in range(4000):
        ps.step(holding(gb, 1))
    assert ps.engine_speed == pytest.approx(car.engine.idle_speed, abs=0.05)
    assert ps.external_torques[0] > 5.0       # it holds idle while the converter drags


def test_torque_reduction_responds_first_order_and_stops_at_its_floor(car):
    from pgbox_sim.model.engine import Engine
    eng = Engine(car.engine)
    eng.set_inputs(pedal=1.0)
    eng.advance(1e-3, 300.0)
    full = eng.torque(300.0)
    eng.set_inputs(reduction=300.0)
    tau = car.engine.reduction_time_constant
    for k in range(1, 61):
        eng.advance(1e-3, 300.0)
        assert eng.reduction == pytest.approx(300.0 * (1 - math.exp(-k * 1e-3 / tau)), rel=1e-9)
    assert eng.torque(300.0) == pytest.approx(full - eng.reduction, rel=1e-12)
    eng.set_inputs(reduction=5000.0)
    for _ in range(200):
        eng.advance(1e-3, 300.0)
    assert eng.torque(300.0) == car.engine.reduction_floor


def test_fuel_cut_at_the_rev_limit(car_without_temperatures):
    car = car_without_temperatures
    gb = car.gearbox
    ps = PowertrainSimulator(car, 1e-3)
    ps.reset(0, 300.0, output_speed=0.0, engine_speed=300.0, setpoints=holding(gb, 0))
    ps.set_inputs(pedal=1.0)
    top = 0.0
    for _ in range(3000):
        ps.step(holding(gb, 0))
        top = max(top, ps.engine_speed)
    assert car.engine.rev_limit < top < car.engine.rev_limit + 15.0
    assert ps.engine.fuel_cut or ps.engine_speed > car.engine.rev_limit - 25.0


def test_energy_balance_of_a_launch_and_a_shift(car):
    """Engine work = kinetic energy + converter loss + clutch and brake losses + road work."""
    gb = car.gearbox
    ps = PowertrainSimulator(car, 1e-3)
    ps.reset(1, 0.0, output_speed=0.0, engine_speed=78.5, setpoints=holding(gb, 1))
    ps.set_inputs(pedal=0.5)
    e_in = e_conv = e_clutch = e_load = 0.0
    nw = len(gb.inertia_names)

    def powers():
        w = ps.speeds
        t_p, t_t = ps.external_torques
        return (ps.input_torque * w[car.engine_index],
                t_p * w[car.engine_index] - t_t * w[car.turbine_index],
                sum(t * s for t, s in zip(ps.torques, ps.slips)),
                ps.load_torque * w[gb.output_index])

    def kinetic():
        return 0.5 * np.dot(np.array(ps.speeds) ** 2, gb.inertia)
    k0, last = kinetic(), powers()
    for k in range(3000):
        sp = holding(gb, 1)
        if k >= 1500:   # 1->2 as a clean swap: C out, E in
            f = min(1.0, (k - 1500) / 300.0)
            sp[gb.clutch_index("C")] = 1.0e6 * (1 - f)
            sp[gb.clutch_index("E")] = 0.6e6 * f
        if k == 2300:
            ps.set_inputs(torque_reduction=100.0)
        ps.step(sp)
        now = powers()
        e_in, e_conv, e_clutch, e_load = (e + 0.5 * (a + b) * 1e-3 for e, a, b in
                                          zip((e_in, e_conv, e_clutch, e_load), last, now))
        last = now
    assert e_conv > 0 and e_clutch > 0 and e_load > 0 and nw == 9
    balance = e_in - (kinetic() - k0) - e_conv - e_clutch - e_load
    assert abs(balance) <= 0.005 * e_in, (e_in, e_conv, e_clutch, e_load, kinetic() - k0)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.pop("engine"), ["converter", "engine"]),
    (lambda d: d["engine"].update(idle_speed=700.0), ["engine.idle_speed", "700"]),
    (lambda d: d["converter"].update(capacity_factor=[[0.0, 8.0], [1.0, 30.0]]),
     ["converter.capacity_factor", "below 1"]),
    (lambda d: d["converter"].update(torque_ratio=[[0.0, 2.0], [0.5, 2.2], [1.0, 1.0]]),
     ["converter.torque_ratio"]),
    (lambda d: d["hydraulics"].update(F9={}), ["hydraulics", "F9"]),
    (lambda d: d["hydraulics"]["defaults"].pop("time_constant"),
     ["hydraulics.A", "time_constant"]),
    (lambda d: d["vehicle"].update(efficiency=1.2), ["vehicle.efficiency", "1.2"]),
    (lambda d: d["engine"].update(full_load=[[0.0, 100.0], [0.0, 200.0]]),
     ["engine.full_load[1]"]),
    (lambda d: d["sensors"]["engine"].update(teeth=-3), ["sensors.engine.teeth", "-3"]),
])
def test_bad_powertrain_files_name_the_field(edit, words):
    data = car_dict()
    edit(data)
    with pytest.raises(ConfigError) as err:
        powertrain_from_dict(data, base_dir=CAR.parent)
    for w in words:
        assert w in str(err.value), str(err.value)


def test_a_launch_scenario_on_the_car_through_fill_and_lock_up(tmp_path):
    """The bundled car scenario: the brake lets go, the car launches on the converter, the
    1->2 swaps C for E on their hydraulics, the lock-up clutch closes in 2nd; every actual
    pressure lags its setpoint, and the on-coming clutch carries nothing before it is full."""
    from pgbox_sim.cli.main import main
    out = tmp_path / "car.csv"
    assert main(["run", str(CONFIG / "scenarios" / "zf_8hp70_car" / "launch_1_2.yaml"),
                 "--out", str(out)]) == 0
    from pgbox_sim.model.run_csv import read_run_csv
    c = read_run_csv(out)
    t = c["t"]
    assert c["vehicle_speed"][0] == 0.0 and c["vehicle_speed"][-1] > 8.0
    assert c["engine_speed"][0] == pytest.approx(78.5)
    kinds = []
    for e in ("BRAKE", "C", "E", "TCC"):
        locked = c[f"locked_{e}"] > 0.5
        kinds.append((e, bool(locked[0]), bool(locked[-1])))
    assert kinds == [("BRAKE", True, False), ("C", True, False), ("E", False, True),
                     ("TCC", False, True)]
    filling = c["fill_E"] < 1.0
    # nothing but the drag of its open plates at the ATF's temperature (docs/model.md sec. 9)
    table = load_powertrain(CAR).thermal.drag
    drag = np.array([table(v) for v in c["atf_temperature"]])
    assert np.all(np.abs(c["torque_E"][filling] - (drag * c["slip_E"])[filling])
                  <= 1e-3 * np.abs(c["torque_E"][filling]) + 1e-12)
    assert np.all(c["pressure_E"][filling] == 0.0)
    first_command = t[np.argmax(c["pressure_command_E"] > 0)]
    full = t[np.argmax(c["fill_E"] >= 1.0)]
    assert full - first_command > 0.03           # a fill delay, then the lag
    assert np.all(c["pressure_E"] <= np.maximum.accumulate(c["pressure_command_E"]) + 1e-6)
    ratio = c["omega_1"][-1] / c["omega_8"][-1]
    assert ratio == pytest.approx(3.1304, rel=1e-3)            # in 2nd
    assert c["engine_speed"][-1] == pytest.approx(c["turbine_speed"][-1], abs=1e-6)  # locked up


def test_a_gearbox_file_may_carry_the_sections_itself(write_yaml):
    box = yaml.safe_load((CONFIG / "gearboxes" / "zf_8hp70.yaml").read_text())
    box["vehicle"] = car_dict()["vehicle"]
    pt = load_powertrain(write_yaml(box, "box_with_vehicle.yaml"))
    assert pt.vehicle is not None and pt.engine is None and "BRAKE" in pt.gearbox.clutch_names
    # and the gearbox alone ignores them
    assert load_gearbox(write_yaml(box, "box_with_vehicle.yaml")).clutch_names == \
        ("A", "B", "C", "D", "E")
