"""The compiled nominal step (pgbox_sim/model/kernel/) against the Python path of the same
simulator: the same results to round-off on every bundled scenario and the reference ones, the
same located events, and the kernel really taking the nominal steps.

Where a test says "to the last bit", both sides truly share the path: the compiled twin and the
Python form make the same IEEE operations in the same order and call the same libm functions
(glibc's exp, atan, sin, cos, which both reach in one process, whichever variant the CPU picks),
and the C is built with -ffp-contract=off (setup.py), so no multiply and add are fused. A
closed form the test composes itself is compared within a few ulps instead, the count and why
beside it: glibc's pow and exp differ in their last bit between hosts, and a formula written
as physics rounds in another order than the kernel's."""
from pathlib import Path

import numpy as np
import pytest

from pgbox_sim.model import step_kernel
from pgbox_sim.model.run import run_scenario, write_table_csv
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.model.powertrain_sim import (DRIVELINE_OUTPUTS, POWERTRAIN_OUTPUTS,
                                            PowertrainSimulator)
from pgbox_sim.model.simulator import GearboxSimulator

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "config" / "scenarios").glob("*/*.yaml")) + sorted(
    (ROOT / "test" / "data").glob("*.yaml"))
REL_TOL = 1e-9   # issue 12: results within 1e-9 of the Python path's, column by column


def python_path(monkeypatch):
    """Simulators built from here on take every step in Python."""
    original = GearboxSimulator._setup_kernel

    def no_kernel(self, *args):
        original(self, *args)
        self._kernel = None
    monkeypatch.setattr(GearboxSimulator, "_setup_kernel", no_kernel)


def relative_error(a, b):
    """Largest difference of `a` from `b`, each column over its own scale (its largest
    magnitude, at least 1): a torque of 0.5 N*m right after a lock is compared on the scale of
    the run's torques, not on its own. A column NaN in both (a part the plant does not have)
    agrees; NaN in one only does not."""
    both = np.isnan(a) & np.isnan(b)
    a, b = np.where(both, 0.0, a), np.where(both, 0.0, b)
    scale = np.maximum(1.0, np.max(np.abs(b), axis=0))
    return float(np.max(np.abs(a - b) / scale))


def test_the_kernel_is_built_here():
    """make setup builds the extension; a missing build must show, not fall back quietly."""
    assert step_kernel.available(), "pgbox_sim.model._step_kernel is not built: run make setup"
    gb = load_scenario(ROOT / "config/scenarios/six_speed/upshift_3_4.yaml").gearbox
    assert GearboxSimulator(gb, 1e-3).kernel


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_same_run_as_the_python_path(path, monkeypatch):
    scenario = load_scenario(path)
    compiled = run_scenario(scenario)
    python_path(monkeypatch)
    plain = run_scenario(load_scenario(path))
    assert compiled.columns == plain.columns
    assert relative_error(compiled.data, plain.data) <= REL_TOL
    assert [e[1:3] for e in compiled.events] == [e[1:3] for e in plain.events]
    for a, b in zip(compiled.events, plain.events):
        assert abs(a[0] - b[0]) < 1e-9 and abs(a[3] - b[3]) <= 1e-6 * max(1.0, abs(b[3]))


@pytest.mark.parametrize("scenario_path", ["six_speed/upshift_3_4.yaml",
                                           "zf_8hp70_car/launch_1_2.yaml"])
def test_the_kernel_takes_the_nominal_steps(scenario_path, monkeypatch):
    """With the kernel, the Python trial step runs only around events (a counter on it): on
    the paper's box, and on the car (engine, converter, hydraulics, vehicle)."""
    calls = []
    original = GearboxSimulator._trial_fast

    def counted(self, *args):
        calls.append(1)
        return original(self, *args)
    monkeypatch.setattr(GearboxSimulator, "_trial_fast", counted)
    scenario = load_scenario(ROOT / "config/scenarios" / scenario_path)
    result = run_scenario(scenario)
    assert len(result.events) >= 2
    assert len(calls) <= 10 * len(result.events)
    calls.clear()
    python_path(monkeypatch)
    run_scenario(scenario)
    assert len(calls) > scenario.n_steps - 20


def _step_by_step(scenario, read_every):
    """Run `scenario` through step() (the node's way), reading outputs() every `read_every`
    steps; the outputs of the steps read, and the final row."""
    sim = GearboxSimulator(scenario.gearbox, scenario.dt)
    rows = scenario.pressures.at(scenario.dt * np.arange(scenario.n_steps + 1)).tolist()
    sim.reset(scenario.gear, scenario.input_speed, shaft_torque=scenario.shaft_torque,
              pressures=rows[0], input_torque=scenario.input_torque,
              load_torque=scenario.load_torque)
    seen = []
    for k in range(1, scenario.n_steps + 1):
        sim.step(rows[k], scenario.input_torque, scenario.load_torque)
        if k % read_every == 0:
            out = sim.outputs()
            seen.append(np.array(out[0] + out[1] + out[2] + out[3] + out[4]
                                 + [float(v) for v in out[5]] + list(out[6:9])))
    return np.array(seen), np.array(sim.row()), sim.events


@pytest.mark.parametrize("read_every", [1, 7])
def test_reading_between_steps_changes_nothing(read_every, monkeypatch):
    """The node's use: a step, then its outputs (the lists made from the kernel's state);
    reading every step or seldom gives the Python path's values."""
    scenario = load_scenario(ROOT / "config/scenarios/six_speed/downshift_4_3.yaml")
    seen, last, events = _step_by_step(scenario, read_every)
    python_path(monkeypatch)
    seen_py, last_py, events_py = _step_by_step(scenario, read_every)
    assert relative_error(seen, seen_py) <= REL_TOL
    assert relative_error(last, last_py) <= REL_TOL
    assert [e[1:3] for e in events] == [e[1:3] for e in events_py] and len(events) == 2


def test_bad_arguments_raise_instead_of_crashing():
    gb = load_scenario(ROOT / "config/scenarios/six_speed/upshift_3_4.yaml").gearbox
    sim = GearboxSimulator(gb, 1e-3)
    sim.reset(3, 180.0, pressures=[0.0, 1e6, 0.0, 1e6, 0.0, 0.0])
    sim.step([0.0, 1e6, 0.0, 1e6, 0.0, 0.0])
    mode = sim.mode
    args = (sim._st, sim._con, mode.fast, mode.react, sim._mask)
    with pytest.raises(ValueError, match="pressures"):
        step_kernel.nominal_step(*args, [0.0] * 5, None, None)
    with pytest.raises(TypeError, match="input_torque"):
        step_kernel.nominal_step(*args, [0.0] * 6, "fast", None)
    with pytest.raises(ValueError, match="st"):
        step_kernel.nominal_step(sim._st[:10].copy(), *args[1:], [0.0] * 6, None, None)
    with pytest.raises(ValueError, match="fast"):
        step_kernel.nominal_step(sim._st, sim._con, mode.fast[:2].copy(), mode.react,
                                 sim._mask, [0.0] * 6, None, None)


@pytest.mark.parametrize("polars_from", [10 ** 9, 0], ids=["python", "polars"])
def test_csv_reads_back_exactly(polars_from, tmp_path, monkeypatch):
    """Both CSV writers print every double so that it reads back bit for bit."""
    import pgbox_sim.model.run as run
    monkeypatch.setattr(run, "POLARS_MIN_VALUES", polars_from)
    rng = np.random.default_rng(7)
    data = np.column_stack([np.arange(50) * 1e-3, rng.normal(0, 300, 50),
                            rng.normal(0, 1e-13, 50), np.zeros(50), 1e6 * rng.random(50)])
    columns = ["t", "omega_1", "slip_F1", "locked_F1", "torque_F1"]
    write_table_csv(tmp_path / "run.csv", columns, data)
    text = (tmp_path / "run.csv").read_text().splitlines()
    assert text[0] == ",".join(columns) and len(text) == 51
    back = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    assert np.array_equal(back, data)


def test_a_closed_loop_sweep_case_scores_the_same(monkeypatch):
    """A sweep case (the car, the example controller, an upshift) through the compiled step
    and through the Python path: the same shift-quality figures."""
    from pgbox_sim.sweeps.sweep_case import run_case
    from pgbox_sim.sweeps.sweep_file import case_input, load_sweep
    sweep = load_sweep(ROOT / "config/sweeps/zf_8hp70_standard.yaml")
    spec = dict(case_input(sweep, sweep.cases()[0]), key="k")
    compiled = run_case(spec)
    python_path(monkeypatch)
    plain = run_case(spec)
    assert [r.get("error") for r in compiled] == [""] * len(compiled)   # no failure
    assert len(compiled) == len(plain) >= 1
    for a, b in zip(compiled, plain):
        for name, value in b.items():
            if isinstance(value, float) and name != "seconds":
                assert a[name] == pytest.approx(value, rel=1e-7, abs=1e-9, nan_ok=True), name


def test_the_losses_compiled_are_the_python_paths_to_the_last_bit(monkeypatch):
    """The plates' and the ATF's heat (the trapezoid of the losses, PowertrainSimulator's
    thermal network's input) from the compiled step's state against the same from the
    Python path's lists, at every step of a kick-down of the car (the converter open, the
    elements slipping in the shift and locked before and after)."""
    from pgbox_sim.testbench.suite_file import load_suite
    from pgbox_sim.testbench.suite_offline import run_case
    original = GearboxSimulator.accumulate_losses
    seen = {"compiled": 0, "slipping": 0}

    def both(self, spec, drag, half, acc):
        compiled = self._kernel is not None and self._arrays_ok
        twin = acc.copy()
        original(self, spec, drag, half, acc)
        kernel, self._kernel = self._kernel, None
        try:
            original(self, spec, drag, half, twin)
        finally:
            self._kernel = kernel
        assert np.array_equal(acc, twin, equal_nan=True), f"t = {self.t}"
        seen["compiled"] += compiled
        n = int(spec[0])
        seen["slipping"] += any(not self.locked[i] for i in spec[3:3 + n].astype(int))
    monkeypatch.setattr(GearboxSimulator, "accumulate_losses", both)
    suite = load_suite(ROOT / "config/tests/zf_8hp70_car.yaml")
    run_case(suite, next(c for c in suite.cases if c.name == "kick_down_from_6"))
    assert seen["compiled"] > 5000 and seen["slipping"] > 100


def test_bad_loss_arguments_raise_instead_of_crashing():
    gb = load_scenario(ROOT / "config/scenarios/six_speed/upshift_3_4.yaml").gearbox
    sim = GearboxSimulator(gb, 1e-3)
    sim.reset(3, 180.0, pressures=[0.0, 1e6, 0.0, 1e6, 0.0, 0.0])
    for _ in range(3):   # the first step in Python, then compiled
        sim.step([0.0, 1e6, 0.0, 1e6, 0.0, 0.0])
    assert sim._arrays_ok and not sim._lists_ok   # the flat state is the current one
    acc = np.zeros(2 * 3)
    call = step_kernel.accumulate_losses
    with pytest.raises(ValueError, match="element index"):
        call(sim._st, sim._con, sim._mask, sim.loss_spec([0, 6]), 0.0, 5e-4, acc)
    with pytest.raises(ValueError, match="converter"):   # this box has no external torques
        call(sim._st, sim._con, sim._mask, sim.loss_spec([0, 1], 0, 1), 0.0, 5e-4, acc)
    with pytest.raises(ValueError, match="acc"):
        call(sim._st, sim._con, sim._mask, sim.loss_spec([0, 1]), 0.0, 5e-4, acc[:5].copy())
    acc[3:] = np.nan   # no losses yet: the first step's count for both its ends
    call(sim._st, sim._con, sim._mask, sim.loss_spec([0, 1]), 0.01, 5e-4, acc)
    # element 0 slips with no pressure: no friction, its drag 0.01 s^2 into the ATF; element
    # 1 is locked and loses nothing. The closed form is written here as physics, not in the
    # kernel's order ((0.01 s) s against 0.01 s^2, a pow): each side rounds two or three
    # times, so they may differ by a couple of ulps on any host; 4 ulps allowed.
    drag = 0.01 * sim.slips[0] ** 2
    assert sim.slips[0] != 0.0 and sim.locked[1]
    np.testing.assert_array_max_ulp(acc, np.array([0.0, 0.0, 5e-4 * (drag + drag), 0.0, 0.0,
                                                   drag]), maxulp=4)


def test_the_road_load_compiled_is_the_python_one_to_the_last_bit():
    """VehicleData.load_torque by the kernel against its Python form: driven and driving back,
    at standstill, uphill and downhill, a speed of round-off."""
    from pgbox_sim.model.powertrain import load_powertrain
    vehicle = load_powertrain("zf_8hp70_car").vehicle
    rng = np.random.default_rng(3)
    speeds = [0.0, -0.0, 1e-12, -1e-12, 0.3, -0.3, 50.0, -50.0, 600.0,
              *rng.uniform(-400.0, 900.0, 300)]
    grades = [0.0, 0.15, -0.15, 0.3, 1e-9, *rng.uniform(-0.4, 0.4, 20)]
    compiled = [vehicle.load_torque(float(w), float(g)) for w in speeds for g in grades]
    python = [vehicle.load_torque_python(float(w), float(g)) for w in speeds for g in grades]
    assert compiled == python
    # driven uphill at speed: the road load plus the climb, through the final drive's losses
    # (the closed form composed here, not the kernel's path: within 2 ulps)
    w, g = 300.0, 0.15
    force = vehicle.wheel_force(vehicle.speed(w), g)
    np.testing.assert_array_max_ulp(
        vehicle.load_torque(w, g),
        force * vehicle.wheel_radius / vehicle.final_drive / vehicle.efficiency, maxulp=2)
    with pytest.raises(TypeError, match="9 floats"):
        step_kernel.road_load((1.0, 2.0), 0.0, 0.0)


def _writer_layout(gb):
    """Byte offsets of every output a powertrain's writer takes, one after the other."""
    nc, nw = gb.n_clutches, len(gb.inertia_names)
    sizes = {"speeds": 8 * nw, "slips": 8 * nc, "torques": 8 * nc, "capacities": 8 * nc,
             "pressures": 8 * nc, "locked": nc, "stamp": 8, "gear": 1, "setpoints": 8 * nc,
             "fill": 8 * nc, "clutch_temperatures": 8 * nc}
    offsets, at = {}, 0
    for name in (*step_kernel.OUTPUT_FIELDS, *POWERTRAIN_OUTPUTS):
        offsets[name], at = at, at + sizes.get(name, 8)
    return offsets, at


@pytest.mark.parametrize("name", ["zf_8hp70_car", "zf_8hp70_car_driveline"])
def test_the_powertrains_outputs_written_by_one_call_are_the_python_writers_bytes(
        name, monkeypatch):
    """The powertrain's output writer, its own doubles gathered by one compiled call
    (doubles_into), against its Python path writing the same into a buffer of the same
    content, at every step of a launch and a 1->2 upshift (pistons filling, the plates
    heating, the car's driveline ringing); both read as what outputs() gives."""
    from pgbox_sim.model.powertrain import load_powertrain
    pt = load_powertrain(name)
    gb = pt.gearbox
    sim = PowertrainSimulator(pt, 1e-3)
    hold = [1.6e6 if i in gb.gears[1] and not gb.free_direction[i] else 0.0
            for i in range(gb.n_clutches)]
    sim.reset(1, 80.0, engine_speed=80.0, setpoints=hold, atf_temperature=60.0)
    offsets, size = _writer_layout(gb)
    compiled = sim.output_writer(offsets)
    monkeypatch.setattr(step_kernel, "doubles_into", None)
    python = sim.output_writer(offsets)
    monkeypatch.undo()
    assert compiled.__qualname__ != python.__qualname__   # two paths, not one twice
    onto = sorted(set(gb.gears[2]) - set(gb.gears[1]))
    sim.set_inputs(pedal=0.6, brake=0.0)
    ours, theirs = bytearray(b"\xff" * size), bytearray(b"\xff" * size)
    slipping = 0
    for k in range(1500):
        sp = list(hold)
        if k >= 700:   # the upshift: the on-coming element filled, the off-going let go
            for i in onto:
                sp[i] = 1.6e6
            for i in set(gb.gears[1]) - set(gb.gears[2]):
                sp[i] = max(0.0, 1.6e6 * (1.0 - (k - 700) / 150.0))
        sim.step(sp)
        compiled(ours, sim.t)
        python(theirs, sim.t)
        assert ours == theirs, f"step {k}"
        slipping += not all(sim.locked[i] for i in onto)
    out = sim.outputs()
    row = np.frombuffer(bytes(ours), dtype=np.uint8)

    def doubles(field, n=1):
        return np.frombuffer(row[offsets[field]:offsets[field] + 8 * n].tobytes(), "<f8")

    nc = gb.n_clutches
    for field in ("pressures", "setpoints", "fill", "clutch_temperatures"):
        assert doubles(field, nc).tolist() == pytest.approx(out[field], nan_ok=True), field
    for field in ("vehicle_speed", "acceleration", "atf_temperature", *DRIVELINE_OUTPUTS):
        assert doubles(field)[0] == pytest.approx(out[field], nan_ok=True), field
    assert out["vehicle_speed"] > 1.0 and slipping > 50 and sim.gear == 2


def test_doubles_into_gathers_scales_and_refuses_what_is_outside():
    buf = bytearray(8 * 5)
    plan = np.array([0, 0, 0, 1.0, 1.0, 1.0,       # a float as it is
                           1, 2, 8, 3.0, 2.0, 1.0,       # a list's third, x 3 / 2
                           -1, 8, 16, 1.0, 4.0, 2.0,     # the buffer's own second, / 4 / 2
                           2, 3, 24, 1.0, 1.0, 1.0,      # a float64 array's fourth
                           3, 1, 32, 10.0, 1.0, 1.0])    # a tuple's second, x 10
    step_kernel.doubles_into(buf, plan, (0.1, [1.0, 2.0, 3.0], np.arange(4.0), (5, 7)))
    assert np.frombuffer(bytes(buf), "<f8").tolist() == [0.1, 3.0 * 3.0 / 2.0,
                                                        3.0 * 3.0 / 2.0 / 4.0 / 2.0, 3.0, 70.0]
    with pytest.raises(IndexError, match="element 5"):
        step_kernel.doubles_into(buf, np.array([0, 5, 0, 1.0, 1.0, 1.0]), ([1.0],))
    with pytest.raises(ValueError, match="offset 40"):
        step_kernel.doubles_into(buf, np.array([0, 0, 40, 1.0, 1.0, 1.0]), (1.0,))
    with pytest.raises(ValueError, match="source 1 of 1"):
        step_kernel.doubles_into(buf, np.array([1, 0, 0, 1.0, 1.0, 1.0]), (1.0,))
    with pytest.raises(ValueError, match="rows of 6"):
        step_kernel.doubles_into(buf, np.zeros(5), (1.0,))
    with pytest.raises(TypeError, match="a tuple"):
        step_kernel.doubles_into(buf, np.zeros(6), [1.0])


def test_the_thermal_step_compiled_is_the_python_ones_to_the_last_bit(monkeypatch):
    """ThermalNetwork.take_heat by the kernel (heat_step) against its Python path, two networks
    of the car side by side: plates heated unevenly, the ATF too, the pump below, inside and
    above the cooling flow's table, steps of 5 ms and 1 ms; the heat taken is zeroed and the
    heat in and out add up as the network's energy balance says."""
    from pgbox_sim.model.powertrain import load_powertrain
    from pgbox_sim.model.thermal import ThermalNetwork
    pt = load_powertrain("zf_8hp70_car")
    data = pt.thermal
    index = list(range(len(data.plates)))
    ours, theirs = ThermalNetwork(data, index, 20.0), ThermalNetwork(data, index, 20.0)
    rng = np.random.default_rng(5)
    flow_xs = data.cooling_flow.xs
    pumps = [0.0, -50.0, flow_xs[0] - 1.0, *flow_xs, flow_xs[-1] + 100.0,
             *rng.uniform(-100.0, 700.0, 200)]
    before = ours.stored_heat(0.0)
    n = len(index)
    for k, pump in enumerate(pumps):
        heat = np.zeros(2 * (n + 1))
        heat[:n + 1] = rng.uniform(0.0, 400.0, n + 1) * (rng.uniform(size=n + 1) < 0.7)
        heat[n + 1:] = 7.0   # the losses at the last step's end: not the heat's, untouched
        twin = heat.copy()
        dt = 5e-3 if k % 3 else 1e-3
        ours.take_heat(heat, dt, pump)
        monkeypatch.setattr(step_kernel, "heat_step", None)
        theirs.take_heat(twin, dt, pump)
        monkeypatch.undo()
        assert heat.tolist() == twin.tolist() == [0.0] * (n + 1) + [7.0] * (n + 1)
        assert ours.plate_temperatures == theirs.plate_temperatures, f"step {k}"
        assert (ours.atf_temperature, ours.heat_in, ours.heat_out) == \
            (theirs.atf_temperature, theirs.heat_in, theirs.heat_out), f"step {k}"
    assert max(ours.plate_temperatures) > 30.0
    assert ours.stored_heat(0.0) - before == pytest.approx(ours.heat_in - ours.heat_out,
                                                           rel=1e-12)
    with pytest.raises(ValueError, match="plates"):
        step_kernel.heat_step(ours._con, ours.plate_temperatures[:-1], np.zeros(n + 1), 1e-3,
                              0.0, 20.0)
    with pytest.raises(ValueError, match="heat"):
        step_kernel.heat_step(ours._con, ours.plate_temperatures, np.zeros(n), 1e-3, 0.0, 20.0)
    with pytest.raises(TypeError, match="list or tuple"):
        step_kernel.heat_step(ours._con, np.zeros(n), np.zeros(n + 1), 1e-3, 0.0, 20.0)
