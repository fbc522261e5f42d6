"""Temperatures in the plant (docs/model.md section 9) against physics: adiabatic plate heating
is the friction loss over the heat capacity; a plate cools to the ATF on the exponential of its
conductance; over a drive the heat stored and cooled away is the mechanical energy the elements
and the converter dissipate; the drag of open elements opposes their slip and slows a cold
coast-down more; a fill in cold oil takes the time its formula gives; without temperatures, or
with temperatures that change nothing, a run is the run without them."""
import math

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from pgbox_sim.model.powertrain import powertrain_from_dict
from pgbox_sim.model.powertrain_sim import PowertrainSimulator
from pgbox_sim.model.run import run_scenario
from pgbox_sim.model.scenario import scenario_from_dict
from pgbox_sim.model.thermal import ThermalNetwork, thermal_from_dict
from pgbox_sim.model.validate import ConfigError

CAR = CONFIG / "powertrains" / "zf_8hp70_car.yaml"
LAUNCH = CONFIG / "scenarios" / "zf_8hp70_car" / "launch_1_2.yaml"
DT = 1e-3


def car_dict():
    return yaml.safe_load(CAR.read_text())


def car(thermal_changes=None, without_thermal=False):
    data = car_dict()
    if without_thermal:
        del data["thermal"], data["sensors"]["atf_temperature"]
    else:
        for key, value in (thermal_changes or {}).items():
            data["thermal"][key] = value
    return powertrain_from_dict(data, base_dir=CAR.parent)


def launch(powertrain, **initial):
    """The bundled launch and 1->2 on `powertrain` (its own gearbox section)."""
    data = yaml.safe_load(LAUNCH.read_text())
    data["initial"].update(initial)
    data.pop("gearbox")
    scenario = scenario_from_dict(data, powertrain=powertrain)
    return run_scenario(scenario).as_columns()


def trapezoid(y, t):
    return float(np.trapezoid(y, t))


def test_adiabatic_plates_heat_by_the_friction_loss_over_their_heat_capacity():
    plant = car({"elements": {"defaults": {"heat_capacity": 600.0, "conductance": 0.0,
                                           "conductance_per_flow": 0.0},
                              "E": {}, "C": {}, "TCC": {"heat_capacity": 400.0}},
                 "drag": [[0.0, 0.0]]})
    c = launch(plant)
    t = c["t"]
    for name, capacity, least in (("E", 600.0, 1000.0), ("C", 600.0, 10.0),
                                  ("TCC", 400.0, 100.0)):
        loss = trapezoid(np.abs(c[f"torque_{name}"] * c[f"slip_{name}"]), t)   # [J]
        assert loss > least, name                       # each one slips in this run
        rise = c[f"temperature_{name}"][-1] - c[f"temperature_{name}"][0]
        assert rise == pytest.approx(loss / capacity, rel=1e-9), name


def test_a_hot_plate_cools_to_the_oil_on_the_exponential_of_its_conductance():
    data = car_dict()["thermal"]
    data["atf"]["heat_capacity"] = 1e15     # a sump that keeps its temperature
    data["elements"] = {"defaults": {"heat_capacity": 600.0, "conductance": 3.0,
                                     "conductance_per_flow": 4.0e6}, "A": {}}
    th = thermal_from_dict(data, ["A"])
    net = ThermalNetwork(th, [0], atf_temperature=80.0)
    net.plate_temperatures = [200.0]
    pump = 300.0                             # [rad/s]: the table gives 3e-5 m^3/s there
    g = 3.0 + 4.0e6 * th.cooling_flow(pump)  # [W/K]
    assert g == pytest.approx(123.0)
    for k in range(1, 10001):
        net.advance_heat(DT, [0.0], 0.0, pump)
        if k % 2500 == 0:
            expected = 80.0 + 120.0 * math.exp(-g * k * DT / 600.0)
            # backward Euler: (1 + g dt / C)^-k, within (g dt / C)^2 k / 2 of the exponential
            assert net.plate_temperatures[0] == pytest.approx(expected, rel=2e-4)
    assert net.atf_temperature == pytest.approx(80.0, abs=1e-6)


def test_over_a_drive_the_heat_is_what_the_elements_and_the_converter_dissipate():
    plant = car()
    c = launch(plant, atf_temperature=40.0)
    t = c["t"]
    th = plant.thermal
    plated = list(th.plates)
    mechanical = sum(trapezoid(c[f"torque_{n}"] * c[f"slip_{n}"], t) for n in plated) \
        + trapezoid(c["pump_torque"] * c["engine_speed"] - c["turbine_torque"] * c["turbine_speed"], t)
    stored = th.atf_heat_capacity * (c["atf_temperature"][-1] - c["atf_temperature"][0]) + sum(
        p.heat_capacity * (c[f"temperature_{n}"][-1] - c[f"temperature_{n}"][0])
        for n, p in th.plates.items())
    cooled = trapezoid(th.cooler_conductance * (c["atf_temperature"] - th.ambient_temperature), t)
    assert mechanical > 20e3                            # the converter's launch: tens of kJ
    assert stored + cooled == pytest.approx(mechanical, rel=0.005)


def test_the_network_keeps_its_energy_to_rounding():
    plant = car()
    ps = PowertrainSimulator(plant, DT)
    gb = plant.gearbox
    line = [1.6e6 if n in ("A", "B", "C") else 0.0 for n in gb.clutch_names]
    ps.reset(1, 0.0, output_speed=0.0, engine_speed=80.0, setpoints=line, atf_temperature=-20.0)
    ps.set_inputs(pedal=1.0, brake=1.0)
    before = ps.thermal.stored_heat(0.0)
    for _ in range(2000):                               # a stall: the converter heats the oil
        ps.step(line)
    net = ps.thermal
    assert net.atf_temperature > -20.0 + 5.0
    assert net.stored_heat(0.0) - before == pytest.approx(net.heat_in - net.heat_out, rel=1e-12)


def test_open_elements_drag_against_their_slip_and_cold_oil_slows_a_coast_down_more():
    plant = car()
    gb = plant.gearbox
    neutral = [1.6e6 if n in ("A", "B") else 0.0 for n in gb.clutch_names]

    def coast(atf):
        ps = PowertrainSimulator(plant, DT)
        ps.reset(0, 0.0, output_speed=20.0 / 0.33 * 3.15, engine_speed=78.5, setpoints=neutral,
                 atf_temperature=atf)
        v0, dissipated = ps.vehicle_speed, 0.0
        for _ in range(3000):
            ps.step(neutral)
            for i, name in enumerate(gb.clutch_names):
                if name in plant.thermal.plates and not ps.locked[i]:
                    power = ps.torques[i] * ps.slips[i]
                    assert power >= 0.0, name           # drag takes energy, never gives it
                    dissipated += power * DT
        return v0 - ps.vehicle_speed, dissipated

    warm_loss, warm_drag = coast(80.0)
    cold_loss, cold_drag = coast(-20.0)
    assert cold_drag > 5.0 * warm_drag > 0.0
    assert cold_loss > warm_loss > 0.0


@pytest.mark.parametrize("atf", [-20.0, 80.0])
def test_a_fill_in_cold_oil_takes_the_time_of_its_formula(atf):
    plant = car()
    gb = plant.gearbox
    e = gb.clutch_index("E")
    data = plant.actuators["E"]
    hold = [1.6e6 if n in ("A", "B", "C") else 0.0 for n in gb.clutch_names]
    ps = PowertrainSimulator(plant, DT)
    ps.reset(1, 150.0, setpoints=hold, atf_temperature=atf)
    command = list(hold)
    command[e] = 0.3e6                                  # [Pa]: the proportional fill flow
    steps = 0
    while ps.fill[e] < 1.0:
        ps.step(command)
        steps += 1
    flow = min(data.max_fill_flow, data.fill_flow_gain * 0.3e6) * \
        plant.thermal.fill_flow_factor(atf)
    expected = data.dead_time + data.fill_volume / flow   # [s]
    assert steps * DT == pytest.approx(expected, abs=1.5 * DT)
    if atf < 0.0:
        assert expected > 1.9 * (data.dead_time + data.fill_volume /
                                 min(data.max_fill_flow, data.fill_flow_gain * 0.3e6))


def test_friction_follows_the_plate_temperature():
    plant = car({"friction_factor": [[0.0, 1.0], [100.0, 1.0], [200.0, 0.5]]})
    ps = PowertrainSimulator(plant, DT)
    gb = plant.gearbox
    hold = [1.6e6 if n in ("A", "B", "C") else 0.0 for n in gb.clutch_names]
    ps.reset(1, 150.0, setpoints=hold)
    c = gb.clutch_index("C")
    k = ps.thermal.index.index(c)
    ps.thermal.plate_temperatures[k] = 150.0            # half-way down the fade: x 0.75
    ps._apply_temperatures()
    assert ps.sim.capacity_factor(c) == pytest.approx(0.75)
    ps.step(hold)                                       # the plate cools a little meanwhile
    factor = ps.sim.capacity_factor(c)
    assert factor == pytest.approx(0.75, abs=1e-3)
    assert ps.capacities[c] == pytest.approx(
        factor * gb.c_F[c] * gb.friction.mu_static * ps.sim.pressures[c], rel=1e-12)


def test_without_temperatures_or_with_neutral_ones_the_run_is_the_same():
    neutral = car({"friction_factor": [[0.0, 1.0]], "fill_flow_factor": [[0.0, 1.0]],
                   "time_constant_factor": [[0.0, 1.0]], "drag": [[0.0, 0.0]]})
    bare = car(without_thermal=True)
    a, b = launch(neutral), launch(bare)
    assert "atf_temperature" not in b and "atf_temperature" in a
    for name, column in b.items():
        assert np.array_equal(column, a[name], equal_nan=True), name


def test_bad_thermal_sections_name_the_field():
    cases = [({"atf": {"heat_capacity": -1.0, "cooler_conductance": 50.0}},
              "thermal.atf.heat_capacity"),
             ({"elements": {"A": {"heat_capacity": 600.0}}}, "thermal.elements.A"),
             ({"elements": {"Z": {}}}, "thermal.elements"),
             ({"drag": [[0.0, -1.0]]}, "thermal.drag[0][1]"),
             ({"ambient_temperature": -300.0}, "thermal.ambient_temperature")]
    for change, field in cases:
        data = car_dict()
        data["thermal"].update(change)
        with pytest.raises(ConfigError) as err:
            powertrain_from_dict(data, base_dir=CAR.parent)
        assert field in str(err.value), (change, str(err.value))
    data = yaml.safe_load(LAUNCH.read_text())
    data.pop("gearbox")
    data["initial"]["atf_temperature"] = -20.0
    with pytest.raises(ConfigError, match="initial.atf_temperature"):
        scenario_from_dict(data, powertrain=car(without_thermal=True))
