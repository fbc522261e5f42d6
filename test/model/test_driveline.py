"""The driveline (model/driveline.py, docs/model.md section 10) against physics: the first
mode against the constrained system's eigenvalue, a three-mass and a two-mass closed form; a
free decay's frequency and damping against the eigenvalue at its speed; the tyre's steady slip
against its law; the energy balance with the shafts' damping and the tyre's slip loss; a
coast-down that only the tyre's loss tells apart from the rigid car's."""
import copy
import math

import numpy as np
import pytest
import yaml

from conftest import CONFIG, DATA, ROOT
from pgbox_sim.control.shift_quality import _shuffle, ShiftQuality
from pgbox_sim.model.driveline import BODY, WHEELS, first_mode
from pgbox_sim.model.powertrain import load_powertrain, powertrain_from_dict
from pgbox_sim.model.powertrain_sim import PowertrainSimulator
from pgbox_sim.model.run import run_scenario
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.model.validate import ConfigError

DT = 1e-3
EVERY = 50   # test/data/regression/before_driveline.py keeps every 50th state
CAR = yaml.safe_load((CONFIG / "powertrains" / "zf_8hp70_car.yaml").read_text())
DRIVELINE = yaml.safe_load(
    (CONFIG / "powertrains" / "zf_8hp70_car_driveline.yaml").read_text())["driveline"]
BOX = yaml.safe_load((CONFIG / "gearboxes" / "zf_8hp70.yaml").read_text())


def box_with(**sections):
    """The bare 8HP70 (its stand-in car taken off the output) with the car's `sections`."""
    data = copy.deepcopy(BOX)
    out = next(m for m in data["inertias"] if m["name"] == "output")
    out["inertia"] -= out.pop("stand_in")
    data.update(copy.deepcopy(sections))
    return powertrain_from_dict(data)


def in_gear(pt, gear, v0, torque=0.0):
    """A plant without an engine in `gear`, every element of it held, at `v0` [m/s]."""
    gb = pt.gearbox
    ps = PowertrainSimulator(pt, DT)
    hold = [3.0e6 if i in gb.gears[gear] else 0.0 for i in range(gb.n_clutches)]
    w_out = v0 / pt.vehicle.wheel_radius * pt.vehicle.final_drive
    ratio = gb.ratio(gear) if gear else None
    ps.reset(gear, w_out * ratio if ratio else 0.0, output_speed=w_out, setpoints=hold,
             input_torque=torque)
    return ps, hold


def driveline_losses(ps):
    """[W] now: the shafts' damping d (w_out - w_wheels)^2 and the tyres' slip loss, the
    tread's force times its relaxation rate plus its damper's power:
    sat(Mc) |v|/sigma u + d_t u' (r w - v), u the deflection, from the outputs alone."""
    pt, w = ps.powertrain, ps.speeds
    tyre, shafts = pt.tyre, pt.gearbox.compliances[0]
    tread = ps.sim.compliance_states[-1]
    d_shafts = w[pt.gearbox.output_index] - w[pt.wheels_index]
    d_tread = w[pt.wheels_index] - w[pt.body_index]
    relax = tyre.relax_per_speed * abs(w[pt.body_index])
    rate = d_tread - relax * tread / tyre.stiffness   # the tread's deflection rate
    return (shafts.damping * d_shafts ** 2,
            tyre.torque_max * math.tanh(tread / tyre.torque_max) * relax * tread / tyre.stiffness
            + tyre.damping * rate * d_tread)


def stored_energy(ps):
    """[J] kinetic in every member, and in the shafts' and the tread's springs."""
    pt = ps.powertrain
    kinetic = 0.5 * np.dot(np.array(ps.speeds) ** 2, pt.gearbox.inertia)
    if pt.tyre is None:
        return kinetic
    shafts, tread = ps.sim.compliance_states[1:]
    return (kinetic + 0.5 * shafts ** 2 / pt.gearbox.compliances[0].stiffness
            + pt.tyre.stored_energy(tread))


@pytest.fixture(scope="module")
def car():
    return load_powertrain("zf_8hp70_car_driveline")


def test_the_first_mode_is_the_eigenvalue_and_the_closed_forms(car):
    gb, v = car.gearbox, car.vehicle
    i2 = v.final_drive ** 2
    k_shafts = DRIVELINE["shafts"]["stiffness"] / i2       # reflected to the output
    tyres = DRIVELINE["tyres"]
    k_tread = tyres["slip_stiffness"] / tyres["relaxation_length"] * v.wheel_radius ** 2 / i2
    j_wheels = gb.inertia[gb.inertia_names.index(WHEELS)]
    j_body = gb.inertia[gb.inertia_names.index(BODY)]
    assert j_body == pytest.approx(v.mass * v.wheel_radius ** 2 / i2)
    for gear in (1, 2, 3):
        # everything upstream of the shafts, rigid in the gear with the lock-up closed: its
        # kinetic energy over the output's speed squared
        basis = gb.rigid_speed_basis(gb.gears[gear])
        w = gb.S @ basis[:, 0]
        j_up = float(w @ (gb.inertia * w)) / w[gb.output_index] ** 2 - j_wheels - j_body
        # undamped three-mass chain up -shafts- wheels -tread- body
        K = np.array([[k_shafts, -k_shafts, 0.0], [-k_shafts, k_shafts + k_tread, -k_tread],
                      [0.0, -k_tread, k_tread]])
        lam = np.sort(np.linalg.eigvals(np.linalg.solve(np.diag([j_up, j_wheels, j_body]), K)).real)
        f3 = math.sqrt(lam[1]) / (2 * math.pi)
        # two masses on the shafts and the tread in series, the wheels on the body
        k = 1.0 / (1.0 / k_shafts + 1.0 / k_tread)
        j2 = j_body + j_wheels
        f2 = math.sqrt(k * (j_up + j2) / (j_up * j2)) / (2 * math.pi)
        freq, zeta = first_mode(gb, gear)
        omega_n = 2 * math.pi * freq / math.sqrt(1 - zeta ** 2)
        # damping aside (not proportional: it moves the natural frequency by some 1 %)
        assert omega_n / (2 * math.pi) == pytest.approx(f3, rel=0.02), gear
        assert freq == pytest.approx(f2, rel=0.03), gear
        assert 2.0 < freq < 6.0 and 0.05 < zeta < 0.25   # shuffle, lightly damped
    # the mode rises through the gears: less inertia upstream
    assert first_mode(gb, 1)[0] < first_mode(gb, 2)[0] < first_mode(gb, 3)[0]


@pytest.mark.parametrize("speed", [0.5, 3.0, 8.0])
def test_a_free_decay_rings_at_the_eigenvalue_of_its_speed_and_decays_at_its_damping(speed):
    """A torque pulse into the box in 2nd at `speed` [m/s], then the ringing of the
    half-shaft torque: its frequency and damping ratio against the linearised system's."""
    pt = box_with(vehicle=CAR["vehicle"], driveline=DRIVELINE)
    ps, hold = in_gear(pt, 2, speed)
    torque, speeds = [], []
    for k in range(3000):
        ps.step(hold, input_torque=150.0 if k < 300 else 0.0)
        torque.append(ps.driveline_outputs()[1])
        speeds.append(ps.vehicle_speed)
    t = np.arange(1, 3001) * DT
    q = ShiftQuality(None, 2, 0.0, 0.0)
    _shuffle(q, t[300:], np.array(torque[300:]))   # the shift-feel metric's own estimate
    # linearised about the body's mean speed over the ringing's first second
    freq, zeta = first_mode(pt.gearbox, 2, tyre=pt.tyre, speed=float(np.mean(speeds[300:1300])))
    assert q.shuffle_frequency == pytest.approx(freq, rel=0.01)
    assert q.shuffle_decay == pytest.approx(zeta, rel=0.05)
    assert zeta > first_mode(pt.gearbox, 2)[1]   # the tyres' slip adds damping


@pytest.mark.parametrize("share", [0.2, 0.8])
def test_the_tyre_slips_at_a_traction_force_as_its_law_says(share):
    """Drive torque balanced by a grade at 5 m/s: once settled the body holds its speed,
    the tyres pass the road's load, and their kinematic slip (r w - v) / v is the law's
    (F_max / C_x) atanh(F / F_max) at that force."""
    pt = box_with(vehicle=CAR["vehicle"], driveline=DRIVELINE)
    v, tyre, gear = pt.vehicle, pt.tyre, 2
    force = share * tyre.force_max                                   # [N] at the tyres
    torque = force * tyre.scale / pt.gearbox.ratio(gear)            # [N*m] into the box
    # the grade whose road load takes that force at 5 m/s (the final drive's loss included)
    need = force * v.efficiency - 0.5 * v.air_density * v.cd_a * 25.0
    theta = math.asin(need / (v.mass * 9.81 * math.hypot(1.0, v.rolling_resistance))) - \
        math.atan(v.rolling_resistance)
    ps, hold = in_gear(pt, gear, 5.0, torque)
    ps.set_inputs(grade=math.tan(theta))
    for _ in range(4000):
        ps.step(hold, input_torque=torque)
    jerk, shafts, wheel, slip = ps.driveline_outputs()
    body = ps.vehicle_speed
    kinematic = (wheel * v.wheel_radius - body) / body
    assert abs(ps.acceleration) < 1e-3 and body == pytest.approx(5.0, rel=0.02)
    passed = tyre.force(ps.sim.compliance_states[-1])   # [N] the tread's
    assert passed == pytest.approx(ps.load_torque / tyre.scale, rel=1e-3)   # the road's load
    assert passed == pytest.approx(force, rel=0.01)
    assert kinematic == pytest.approx(tyre.law_slip(passed), rel=1e-3)
    assert slip == pytest.approx(kinematic, rel=1e-3)   # the reported slip is the tread's
    assert shafts == pytest.approx(force * v.wheel_radius, rel=1e-3)   # at the wheels


def test_energy_balance_with_the_shafts_damping_and_the_tyres_slip_loss(car):
    """Engine work = kinetic and spring energy + converter, clutch, shaft-damping and tyre
    losses + road work, over a launch and a 1->2, to 0.5 %."""
    gb = car.gearbox
    ps = PowertrainSimulator(car, DT)
    hold = [1.6e6 if i in gb.gears[1] else 0.0 for i in range(gb.n_clutches)]
    ps.reset(1, 0.0, output_speed=0.0, engine_speed=78.5, setpoints=hold)
    ps.set_inputs(pedal=0.5)

    def powers():
        w = ps.speeds
        t_p, t_t = ps.external_torques[:2]
        return (ps.input_torque * w[car.engine_index],
                t_p * w[car.engine_index] - t_t * w[car.turbine_index],
                sum(t * s for t, s in zip(ps.torques, ps.slips)),
                *driveline_losses(ps), ps.load_torque * w[car.body_index])
    e0, last = stored_energy(ps), powers()
    work = np.zeros(len(last))
    for k in range(3000):
        sp = list(hold)
        if k >= 1500:   # 1->2 as a clean swap: C out, E in
            f = min(1.0, (k - 1500) / 300.0)
            sp[gb.clutch_index("C")] = 1.6e6 * (1 - f)
            sp[gb.clutch_index("E")] = 0.8e6 * f
        ps.step(sp)
        now = powers()
        work += 0.5 * (np.array(last) + np.array(now)) * DT
        last = now
    e_in, e_conv, e_clutch, e_shafts, e_tyre, e_load = work
    assert min(e_conv, e_clutch, e_shafts, e_tyre, e_load) > 0.0
    assert ps.gear == 2 and ps.vehicle_speed > 3.0
    stored = stored_energy(ps) - e0
    balance = e_in - stored - e_conv - e_clutch - e_shafts - e_tyre - e_load
    assert abs(balance) <= 0.005 * e_in, (e_in, work, stored)
    assert e_shafts + e_tyre > 10 * abs(balance)   # the driveline's losses are resolved


def test_a_coast_down_differs_from_the_rigid_cars_by_the_tyres_loss_alone():
    """Neutral, 30 m/s, 20 s of rolling and air resistance: the car with the driveline and
    the same car rigid on its output (the wheels' inertia on the output) end at the same
    speed but for the tyres' loss: the energy they end with differs by the driveline's losses
    and the road work that its slightly lower body speed saves, to a millijoule."""
    vehicle = CAR["vehicle"]
    soft = box_with(vehicle=vehicle, driveline=DRIVELINE)
    data = copy.deepcopy(BOX)
    out = next(m for m in data["inertias"] if m["name"] == "output")
    out["inertia"] += DRIVELINE["wheel_inertia"] / vehicle["final_drive"] ** 2 - out.pop("stand_in")
    rigid = powertrain_from_dict({**data, "vehicle": copy.deepcopy(vehicle)})
    runs = {}
    for name, pt in (("soft", soft), ("rigid", rigid)):
        ps, hold = in_gear(pt, 0, 30.0)
        e0 = stored_energy(ps)

        def powers():
            losses = driveline_losses(ps) if pt.tyre is not None else (0.0, 0.0)
            return np.array([ps.load_torque * ps.speeds[pt.body_index], *losses])
        work, last = np.zeros(3), powers()
        for _ in range(20000):
            ps.step(hold, input_torque=0.0)
            now = powers()
            work += 0.5 * (now + last) * DT
            last = now
        runs[name] = (ps.vehicle_speed, stored_energy(ps), e0, work)
    (v_soft, e_soft, e0_soft, w_soft), (v_rigid, e_rigid, e0_rigid, w_rigid) = \
        runs["soft"], runs["rigid"]
    tyre_loss = w_soft[2]
    assert 20.0 < v_rigid < 28.0 and v_soft < v_rigid
    assert v_soft == pytest.approx(v_rigid, rel=1e-5)
    assert 0.1 < tyre_loss < 10.0   # [J] rolling losses of some 500 N at 0.2 % slip
    assert (e_rigid - e0_rigid) - (e_soft - e0_soft) == pytest.approx(
        w_soft[1] + tyre_loss + w_soft[0] - w_rigid[0], abs=1e-3)


def test_without_a_driveline_nothing_changes():
    """A plant without a driveline runs as it did before there was one: the car, the paper's
    box with its shaft and a bare box, every column the runs had then, to 1e-12 of its
    quantity's scale (test/data/regression/before_driveline.py wrote them with the code before
    the driveline: they were the same to the last bit on the machine that wrote them).

    The scale is the largest magnitude among the run's columns of the same quantity (the
    speeds ``omega_*``, the torques ``torque_*``, ...), at least 1: a member at rest has a
    speed of round-off only (1e-11 rad/s beside 500 rad/s), which another CPU's BLAS kernels
    (AVX-512 against AVX2) change in its last bits."""
    before = np.load(DATA / "regression" / "before_driveline.npz")
    runs, scales = {}, {}
    for key in before.files:
        group = key.split("|")[0], key.split("|")[1].split("_")[0]
        scales[group] = max(scales.get(group, 1.0), float(np.max(np.abs(before[key]))))
    for key in before.files:
        rel, column = key.split("|")
        if rel not in runs:
            runs[rel] = run_scenario(load_scenario(ROOT / rel))
        now = runs[rel].column(column)[::EVERY]
        old = before[key]
        assert now.shape == old.shape, key
        assert np.max(np.abs(now - old)) <= 1e-12 * scales[rel, column.split("_")[0]], key
    assert len(runs) == 3
    rigid = load_powertrain("zf_8hp70_car")
    assert rigid.driveline is None and rigid.gearbox.compliances == ()
    assert rigid.body_index == rigid.wheels_index == rigid.gearbox.output_index


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.pop("vehicle"), ["driveline", "vehicle"]),
    (lambda d: d["driveline"]["tyres"].update(friction=-1.0), ["driveline.tyres.friction", "-1"]),
    (lambda d: d["driveline"].update(driven_load=1.5), ["driveline.driven_load", "1.5"]),
    (lambda d: d["driveline"]["shafts"].pop("stiffness"), ["driveline.shafts", "stiffness"]),
    (lambda d: d["driveline"].update(axle=2), ["driveline", "axle"]),
])
def test_bad_driveline_sections_name_the_field(edit, words):
    data = {"gearbox": "zf_8hp70", "vehicle": copy.deepcopy(CAR["vehicle"]),
            "driveline": copy.deepcopy(DRIVELINE)}
    edit(data)
    with pytest.raises(ConfigError) as err:
        powertrain_from_dict(data, base_dir=CONFIG / "powertrains")
    for word in words:
        assert word in str(err.value), str(err.value)


def test_a_powertrain_builds_on_another_and_a_loop_of_them_is_named(tmp_path):
    """zf_8hp70_car_driveline is zf_8hp70_car and a driveline section: every section of the
    car's file, its own added; two files that name each other are refused by name."""
    car, soft = load_powertrain("zf_8hp70_car"), load_powertrain("zf_8hp70_car_driveline")
    assert soft.vehicle == car.vehicle and soft.engine.inertia == car.engine.inertia
    assert sorted(soft.actuators) == sorted(car.actuators) and soft.sensors == car.sensors
    assert soft.thermal.plates == car.thermal.plates
    assert soft.gearbox.clutch_names == car.gearbox.clutch_names
    assert set(soft.gearbox.inertia_names) == set(car.gearbox.inertia_names) | {WHEELS, BODY}
    assert car.driveline is None and soft.driveline is not None
    (tmp_path / "a.yaml").write_text("gearbox: b.yaml\n")
    (tmp_path / "b.yaml").write_text("gearbox: a.yaml\n")
    with pytest.raises(ConfigError) as err:
        load_powertrain(tmp_path / "a.yaml")
    assert "names itself" in str(err.value) and "a.yaml" in str(err.value)


def test_a_stand_in_car_must_be_part_of_the_members_inertia():
    data = copy.deepcopy(BOX)
    out = next(m for m in data["inertias"] if m["name"] == "output")
    out["stand_in"] = out["inertia"] + 1.0
    with pytest.raises(ConfigError) as err:
        powertrain_from_dict(data)
    assert "stand_in" in str(err.value) and "below" in str(err.value)
