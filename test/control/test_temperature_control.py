"""The example controller's temperature functions (control/temperature.py): the plates'
estimate against its closed form, the fills stretched by the ATF temperature read, shifts onto
a plate the protection holds off refused with the reason, codes at their levels, bad
parameters named."""
import math

import pytest

from pgbox_sim.control.shift_control import ShiftController
from pgbox_sim.control.shift_plan import ShiftParams
from pgbox_sim.control.temperature import PlateTemperatures, TemperatureParams, temperature_params
from pgbox_sim.model.gearbox_file import load_gearbox
from pgbox_sim.model.validate import ConfigError

PARAMS = TemperatureParams(fill_temperatures=(-20.0, 40.0), fill_time_factors=(2.0, 1.0),
                           fill_pressure_factors=(1.5, 1.0), warn_temperature=150.0,
                           limit_temperature=170.0, protection_hysteresis=30.0,
                           plate_heat_capacity=600.0, plate_conductance=120.0)


def test_the_estimate_heats_to_the_steady_state_of_its_loss_on_its_time_constant():
    gb = load_gearbox("zf_8hp70")
    plates = PlateTemperatures(gb, PARAMS)
    plates.read_atf(80.0)
    c = gb.clutch_index("C")
    slips = [0.0] * gb.n_clutches
    slips[c] = 50.0                                     # [rad/s]
    command = [0.0] * gb.n_clutches
    command[c] = 0.30e6                                 # [Pa]: 0.22 MPa above the kiss point
    fr = gb.friction
    power = (fr.a + fr.b * math.exp(-fr.decay * 50.0)) * gb.c_F[c] * 0.22e6 * 50.0   # [W]
    plates.update(0.0, slips, command)
    for k in range(1, 5001):
        plates.update(k * 1e-3, slips, command)
    tau = 600.0 / 120.0
    expected = 80.0 + power / 120.0 * (1.0 - math.exp(-5.0 / tau))
    assert plates.temperatures[c] == pytest.approx(expected, rel=1e-9)
    assert plates.temperatures[gb.clutch_index("A")] == pytest.approx(80.0)   # no slip, cools


def _controller(gb):
    ctl = ShiftController(gb, ShiftParams(fill_time=0.08, fast_fill_time=0.05,
                                          fast_fill_pressure=1.0e6, max_input_speed=650.0),
                          temperature=PARAMS)
    hold = [1.0e6 if i in gb.gears[3] else 0.0 for i in range(gb.n_clutches)]
    ctl.on_state(0.0, 3, 300.0, 300.0 / gb.ratio(3), [0.0] * gb.n_clutches,
                 [i in gb.gears[3] for i in range(gb.n_clutches)])
    return ctl, hold


def test_cold_oil_stretches_the_fills_as_the_table_says():
    gb = load_gearbox("zf_8hp70")
    ctl, _ = _controller(gb)
    assert ctl._shift_params().fill_time == pytest.approx(0.08)      # no reading yet: as set
    ctl.on_atf_temperature(0.0, 10.0)                                # half-way: x 1.5, x 1.25
    prm = ctl._shift_params()
    assert (prm.fill_time, prm.fast_fill_time, prm.fast_fill_pressure) == pytest.approx(
        (0.12, 0.075, 1.25e6))
    ctl.on_atf_temperature(0.0, -40.0)                               # held below the table
    assert ctl._shift_params().fill_time == pytest.approx(0.16)


def test_a_hot_plate_refuses_the_shifts_onto_it_and_reports_at_its_levels():
    gb = load_gearbox("zf_8hp70")
    ctl, _ = _controller(gb)
    ctl.on_atf_temperature(0.0, 80.0)
    d = gb.clutch_index("D")                                         # 3rd BCE -> 4th BDE
    ctl.plates.temperatures[d] = 160.0
    ctl.on_state(0.001, 3, 300.0, 300.0 / gb.ratio(3), [0.0] * gb.n_clutches,
                 [i in gb.gears[3] for i in range(gb.n_clutches)])
    ctl.plates.temperatures[d] = 175.0
    ctl.on_state(0.002, 3, 300.0, 300.0 / gb.ratio(3), [0.0] * gb.n_clutches,
                 [i in gb.gears[3] for i in range(gb.n_clutches)])
    faults = [(e.code, e.level) for e in ctl.events if e.kind == "fault"]
    assert faults == [("CLUTCH_HOT", "WARN"), ("CLUTCH_PROTECTION", "ERROR")]
    ev = ctl.request(4)
    assert ev.kind == "refused" and "clutch protection: D at" in ev.message
    assert ctl.request(2).kind == "accepted"                         # 2nd ABE: not onto D


def test_bad_temperature_parameters_name_the_parameter():
    for values, field in (({"temperature_fill_temperatures": [0.0, 40.0],
                            "temperature_fill_time_factors": [2.0]}, "fill_time_factors"),
                          ({"temperature_fill_temperatures": [40.0, 0.0]}, "fill_temperatures"),
                          ({"temperature_fill_temperatures": "cold"}, "temperature_fill_temperatures"),
                          ({"temperature_warn_temperature": 200.0,
                            "temperature_limit_temperature": 150.0}, "limit_temperature")):
        with pytest.raises(ConfigError, match=field):
            temperature_params(values)


@pytest.mark.parametrize("conductance", [120.0, 0.0])
def test_the_compiled_estimate_gives_the_python_loops_doubles(conductance):
    """kernel/plates.c against its Python twin: the same plates to the last bit over a drive of
    random slips and commands (some below the kiss point, some slips zero), the same
    thresholds crossed at the same states, with and without cooling."""
    import numpy as np
    from dataclasses import replace

    gb = load_gearbox("zf_8hp70")
    prm = replace(PARAMS, plate_conductance=conductance, kiss_pressure=0.08e6)
    compiled, python = PlateTemperatures(gb, prm), PlateTemperatures(gb, prm)
    assert compiled._compiled, "the control kernel is built (make setup)"
    python._compiled = False
    rng = np.random.default_rng(7)
    crossings = []
    for plates in (compiled, python):
        plates.read_atf(90.0)
        got = []
        for k in range(4000):
            slips = rng.normal(0.0, 60.0, gb.n_clutches) * (rng.random(gb.n_clutches) < 0.6)
            command = rng.uniform(0.0, 1.2e6, gb.n_clutches)
            got.append(plates.update(k * 1e-3, slips.tolist(), command.tolist()))
        crossings.append(got)
        rng = np.random.default_rng(7)
    assert np.array_equal(compiled._temps, python._temps)
    assert crossings[0] == crossings[1]
    assert any(w or h for w, h in crossings[0]) and compiled.hot == python.hot
