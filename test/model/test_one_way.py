"""One-way clutches in the exact lock framework, on the ZF 3HP22 (docs/model.md section 3):
1st carried by the freewheel, its overrun in coast, the 1->2 shift on one brake, 1st with
engine braking, and the freewheel locking by itself on the 2->1 downshift. Checked against
physics: the sign rule of the freewheel, kinematics, the static torque split and the energy
balance."""
import numpy as np
import pytest

from conftest import CONFIG, energy_balance
from pgbox_sim.model.gear_analysis import static_torques
from pgbox_sim.model.gearbox_file import load_gearbox
from pgbox_sim.model.run import run_scenario
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.model.simulator import GearboxSimulator

SCENARIOS = CONFIG / "scenarios" / "zf_3hp22"


@pytest.fixture(scope="module")
def box():
    return load_gearbox(CONFIG / "gearboxes" / "zf_3hp22.yaml")


def run(name):
    return run_scenario(load_scenario(SCENARIOS / f"{name}.yaml"))


def col(result, name):
    return result.column(name)


def assert_energy_closes(result, tol=0.005):
    balance, e = energy_balance(result)
    assert abs(balance) <= tol * abs(e["input"]), e


def assert_freewheel_sign_rule(result):
    """Locked: it carries T <= 0 (free: positive); free: no torque and slip >= 0."""
    locked = col(result, "locked_OWC") > 0.5
    torque, slip = col(result, "torque_OWC"), col(result, "slip_OWC")
    assert np.all(torque[locked] <= 1e-9)
    assert np.all(torque[~locked] == 0.0)
    assert np.all(slip[~locked] >= -1e-9)


def test_first_in_drive_is_carried_by_the_freewheel(box):
    result = run("drive_1st_freewheel")
    assert np.all(col(result, "locked_OWC") > 0.5) and np.all(col(result, "locked_FWD") > 0.5)
    assert not result.events
    w_in = col(result, f"omega_{box.input_index + 1}")
    w_out = col(result, f"omega_{box.output_index + 1}")
    np.testing.assert_allclose(w_in / w_out, 2.733, rtol=5e-4)   # the published 1st
    assert w_in[-1] > w_in[0]                                     # the car pulls away
    assert_freewheel_sign_rule(result)
    # it carries the reaction that the static balance of 1st gives (-1.733 per N*m of input),
    # less what accelerating the members takes
    static = static_torques(box, 1)["elements"][box.clutch_index("OWC")] * 250.0
    assert static < col(result, "torque_OWC")[-1] < 0.8 * static < 0.0
    assert_energy_closes(result)


def test_coast_frees_the_freewheel_at_once(box):
    result = run("coast_1st_freewheel")
    (t, clutch, kind, torque, _), = result.events
    assert (clutch, kind) == ("OWC", "unlock")
    assert 0.30 < t < 0.32          # inside the torque ramp, when its reaction reaches zero
    assert abs(torque) < 1e-6
    after = col(result, "t") > t + 0.01
    assert np.all(col(result, "slip_OWC")[after] > 0.0)       # overruns on its free side
    # free: the input runs down under drag, the car rolls on (no engine braking)
    w_in = col(result, f"omega_{box.input_index + 1}")
    w_out = col(result, f"omega_{box.output_index + 1}")
    assert w_in[-1] < w_in[after][0] and w_in[-1] / w_out[-1] < 2.7
    assert_freewheel_sign_rule(result)
    assert_energy_closes(result)


def test_one_two_upshift_on_one_brake_frees_the_freewheel_by_itself(box):
    result = run("upshift_1_2_freewheel")
    kinds = [(c, k) for _, c, k, _, _ in result.events]
    assert kinds == [("OWC", "unlock"), ("B2", "lock")]
    t_free = result.events[0][0]
    i = int(np.searchsorted(col(result, "t"), t_free))
    # the moment the brake takes the reaction over: its friction torque has reached what the
    # freewheel carried, so the freewheel's reaction passes zero (the torque phase ends)
    assert abs(col(result, "torque_OWC")[i - 1]) < 0.05 * abs(col(result, "torque_OWC")[0])
    assert np.all(col(result, "locked_LR") < 0.5)          # no overlap: LR never engaged
    w_in = col(result, f"omega_{box.input_index + 1}")
    w_out = col(result, f"omega_{box.output_index + 1}")
    assert w_in[-1] / w_out[-1] == pytest.approx(1.5616, rel=1e-3)    # 2nd
    assert box.gear_of(i for i, c in enumerate(box.clutch_names)
                       if col(result, f"locked_{c}")[-1] > 0.5) == 2
    assert_freewheel_sign_rule(result)
    assert_energy_closes(result)


def test_first_with_engine_braking_holds_under_drag(box):
    result = run("engine_braking_1E")
    t = col(result, "t")
    drive, coast = t < 0.29, t > 0.35
    # in drive the brake and the freewheel are a redundant pair: the minimum-norm split
    np.testing.assert_allclose(col(result, "torque_LR")[drive], col(result, "torque_OWC")[drive],
                               rtol=1e-9)
    assert np.all(col(result, "locked_OWC")[coast] < 0.5)    # freed when the torque reversed
    assert np.all(col(result, "locked_LR") > 0.5)            # the brake held throughout
    assert np.all(col(result, "torque_LR")[coast] > 0.0)     # now against the other way
    w_in = col(result, f"omega_{box.input_index + 1}")
    w_out = col(result, f"omega_{box.output_index + 1}")
    np.testing.assert_allclose(w_in / w_out, 2.733, rtol=5e-4)      # 1st throughout
    assert w_out[-1] < w_out[coast][0]                               # the engine brakes the car
    gear_ids = {box.gear_of(j for j, c in enumerate(box.clutch_names)
                            if col(result, f"locked_{c}")[k] > 0.5) for k in range(t.size)}
    assert gear_ids == {box.gear_by_label("1E")}
    assert_freewheel_sign_rule(result)
    assert_energy_closes(result)


def test_two_one_downshift_by_releasing_the_brake_locks_the_freewheel_by_itself(box):
    """Release the 2nd brake under drive torque: the input speeds up until the reaction carrier
    comes to rest from its free side, and the freewheel takes 1st without being told."""
    sim = GearboxSimulator(box, 1e-3)
    p = [0.0] * box.n_clutches
    p[box.clutch_index("FWD")] = p[box.clutch_index("B2")] = 1.0e6
    sim.reset(2, 150.0, pressures=p, input_torque=200.0, load_torque=300.0)
    assert sim.gear == 2 and sim.slips[box.clutch_index("OWC")] > 0.0
    for k in range(1000):
        p[box.clutch_index("B2")] = max(0.0, 1.0e6 * (1.0 - k / 50.0))
        sim.step(p, 200.0, 300.0)
    assert [(c, kind) for _, c, kind, _, _ in sim.events] == [("B2", "unlock"), ("OWC", "lock")]
    assert sim.gear == 1
    w = sim.speeds
    assert w[box.input_index] / w[box.output_index] == pytest.approx(2.7331, rel=1e-4)
    assert sim.torques[box.clutch_index("OWC")] < 0.0


def test_pressure_to_a_one_way_clutch_is_an_error_in_a_scenario(write_yaml):
    import yaml
    data = yaml.safe_load((SCENARIOS / "drive_1st_freewheel.yaml").read_text())
    data["gearbox"] = str(CONFIG / "gearboxes" / "zf_3hp22.yaml")
    data["pressures"]["OWC"] = [[0.0, 1.0e6]]
    from pgbox_sim.model.validate import ConfigError
    with pytest.raises(ConfigError, match=r"pressures\.OWC.*one-way"):
        load_scenario(write_yaml(data))


def test_beside_the_brake_the_freewheel_shares_again_when_drive_returns(box):
    """1E: drive (the pair shares), coast (the freewheel frees, the brake holds), drive again:
    the freewheel, held at zero slip by the brake, locks again and the split is min-norm."""
    sim = GearboxSimulator(box, 1e-3)
    p = [0.0] * box.n_clutches
    p[box.clutch_index("FWD")] = p[box.clutch_index("LR")] = 1.0e6
    sim.reset(box.gear_by_label("1E"), 150.0, pressures=p, input_torque=150.0, load_torque=0.0)
    LR, OWC = box.clutch_index("LR"), box.clutch_index("OWC")
    for torque, locked in ((150.0, True), (-60.0, False), (150.0, True)):
        for _ in range(100):
            sim.step(p, torque, 0.0)
        assert sim.locked[OWC] is locked and sim.locked[LR]
        if locked:
            assert sim.torques[OWC] == pytest.approx(sim.torques[LR], rel=1e-9)
            assert sim.torques[OWC] < 0.0
        else:
            assert sim.torques[OWC] == 0.0 and sim.torques[LR] > 0.0
    assert [(c, k) for _, c, k, _, _ in sim.events] == [("OWC", "lock"), ("OWC", "unlock"),
                                                        ("OWC", "lock")]
    assert sim.gear == box.gear_by_label("1E")
