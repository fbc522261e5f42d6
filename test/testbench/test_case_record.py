"""The offline case record (testbench/case_record.py): what the compiled output writer puts in its
buffer is, column by column and to the last bit, what the model's own outputs and CSV row say
at each tick, through a shift (no gear), on a car and on a bare gearbox."""
import math

import numpy as np
import pytest

from pgbox_sim.control.shift_control import ShiftController
from pgbox_sim.control.shift_plan import ShiftParams
from pgbox_sim.model.powertrain import load_powertrain
from pgbox_sim.model.powertrain_sim import DRIVELINE_OUTPUTS, PowertrainSimulator
from pgbox_sim.model.run_csv import csv_columns
from pgbox_sim.testbench.case_record import CHECK_EVERY, CaseRecord, NonFiniteState
from pgbox_sim.testbench.suite_offline import example_params


def _expected(sim):
    """One tick as the runner recorded it before: the CSV row and the outputs' dict."""
    out = sim.outputs()
    return sim.sim.row() + [math.nan if out["gear"] is None else out["gear"],
                            out["engine_speed"], out["turbine_speed"], out["vehicle_speed"],
                            out["acceleration"], *out["pressures"], *out["setpoints"],
                            out["atf_temperature"], *out["clutch_temperatures"],
                            *(out[name] for name in DRIVELINE_OUTPUTS)]


def _names(gb):
    return (csv_columns(gb) + ["gear", "engine_speed", "turbine_speed", "vehicle_speed",
                               "vehicle_acceleration"]
            + [f"pressure_{c}" for c in gb.clutch_names]
            + [f"pressure_command_{c}" for c in gb.clutch_names]
            + ["atf_temperature"] + [f"temperature_{c}" for c in gb.clutch_names]
            + list(DRIVELINE_OUTPUTS))


@pytest.mark.parametrize("plant, gear", [("zf_8hp70_car", 1), ("six_speed", 3),
                                         ("zf_8hp70_car_driveline", 1)])
def test_each_column_is_the_models_own_output_at_each_tick_through_a_shift(plant, gear):
    pt = load_powertrain(plant)
    gb = pt.gearbox
    sim = PowertrainSimulator(pt, 1e-3)
    prm = example_params("zf_8hp70_car")[0] if pt.vehicle is not None else ShiftParams()
    hold = [prm.holding_pressure if i in gb.gears[gear] and not gb.free_direction[i] else 0.0
            for i in range(gb.n_clutches)]
    if pt.vehicle is not None:
        sim.set_inputs(pedal=0.3)
        sim.reset(gear, 300.0, output_speed=300.0 / gb.ratio(gear), setpoints=hold)
    else:
        sim.reset(gear, 150.0, setpoints=hold, load_torque=300.0)
    events = []
    ctl = ShiftController(gb, prm, on_event=lambda ev: events.append((ev.kind, ev.message)))
    n = 1200
    record, expected = CaseRecord(sim, n + 1), []
    record.take()
    expected.append(_expected(sim))
    for k in range(n):
        if k == 100:
            ctl.request(gear + 1)
        p = ctl.on_state(sim.t, sim.gear, sim.speeds[gb.input_index],
                         sim.speeds[gb.output_index], sim.slips, sim.locked)
        sim.step(p, None, None if pt.vehicle is not None else 300.0)
        record.take()
        expected.append(_expected(sim))
    columns = record.columns()
    assert list(columns) == _names(gb)
    expected = np.array(expected)
    for j, name in enumerate(columns):
        np.testing.assert_array_equal(columns[name], expected[:, j], err_msg=name)
    gears = columns["gear"]
    assert events[-1][0] == "done" and gears[0] == gear and gears[-1] == gear + 1   # the shift
    if pt.thermal is not None:   # the on-coming element's (1->2: E) plates heat in the shift
        assert columns["temperature_E"].max() > columns["temperature_E"][0] + 0.1
    else:
        assert np.isnan(columns["atf_temperature"]).all()
    if pt.vehicle is None:   # its slipping phase in no gear; no engine, no vehicle
        assert np.isnan(gears).any() and np.isnan(columns["engine_speed"]).all()
        assert np.isnan(columns["vehicle_speed"]).all()


def test_a_non_finite_state_is_reported_with_the_first_such_time():
    pt = load_powertrain("six_speed")
    gb = pt.gearbox
    sim = PowertrainSimulator(pt, 1e-3)
    hold = [1.0e6 if i in gb.gears[3] else 0.0 for i in range(gb.n_clutches)]
    sim.reset(3, 150.0, setpoints=hold, load_torque=300.0)
    record = CaseRecord(sim, 3 * CHECK_EVERY)
    record.take()
    for k in range(10):
        sim.step(hold, None, 300.0)
        record.take()
    sim.step(hold, None, math.nan)
    with pytest.raises(NonFiniteState) as err:
        for k in range(2 * CHECK_EVERY):
            record.take()
            sim.step(hold, None, 300.0)
    assert err.value.t == pytest.approx(0.011) and "t = 0.0110 s" in str(err.value)
