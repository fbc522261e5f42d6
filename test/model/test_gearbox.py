"""The gearbox as data: kinematics, mass matrix (eqs. 5-8), reactions (Table 1), ratios."""
import copy

import numpy as np
import pytest

from pgbox_sim.model.gearbox import GEAR_NEUTRAL
from pgbox_sim.model.gearbox_file import gearbox_from_dict
from pgbox_sim.model.modes import ModeTable


def paper_mass_matrix(J, k1, k2, k3, k4):
    """Eqs. 5-8 of the paper (the test oracle), for q = (w1, w2, w4, w8)."""
    J1, J2, J3, J4, J5, J6, J7, J8 = J
    Ja = J1 + J3 * k1 ** 2
    Jb = J3 * k1 * (1 - k1)
    Jc = J2 + J3 * (1 - k1) ** 2
    Jd = J4 + J5 * ((k2 + k3 - 1) / (k2 * k3)) ** 2 + J6 / k3 ** 2 + J7 / (k3 ** 2 * k4 ** 2)
    Je = (J5 * (k2 + k3 - 1) / (k2 * k3) * (1 - k2) * (1 - k3) / (k2 * k3)
          - J6 * (1 - k3) / k3 ** 2 - J7 * (1 - k3 * k4) / (k3 ** 2 * k4 ** 2))
    Jf = (J8 + J5 * (1 - k2) ** 2 * (1 - k3) ** 2 / (k2 ** 2 * k3 ** 2)
          + J6 * (1 - k3) ** 2 / k3 ** 2 + J7 * (1 - k3 * k4) ** 2 / (k3 ** 2 * k4 ** 2))
    return np.array([[Ja, Jb, 0, 0], [Jb, Jc, 0, 0], [0, 0, Jd, Je], [0, 0, Je, Jf]])


def paper_multipliers(M, Q, k1, k2, k3):
    """Table 1: lambda_F1, lambda_F2, lambda_F4 for single locks."""
    Ja, Jb, Jc = M[0, 0], M[0, 1], M[1, 1]
    Jd, Je, Jf = M[2, 2], M[2, 3], M[3, 3]
    Q1, Q2, Q4, Q8 = Q
    l1 = ((Ja + Jb) * Q2 - (Jb + Jc) * Q1) / (Ja + 2 * Jb + Jc)
    A = (Jb * (1 - k1) - Jc * k1) / (Ja * (1 - k1) - Jb * k1)
    l2 = (A * Q1 - Q2) / ((1 - k1) - A * k1)
    B2, B3 = 1 - k2 - k3, (1 - k2) * (1 - k3)
    B1 = B3 / B2
    l4 = (((Jd * B1 + Je) * Q8 - (Je * B1 + Jf) * Q4)
          / (Jf * B2 + Jd * B1 * B3 + Je * (B3 + B1 * B2)))
    return l1, l2, l4


def randomized(base, rng):
    data = copy.deepcopy(base)
    J = rng.uniform(0.5, 30.0, size=8)
    k = rng.uniform(-3.5, -1.2, size=4)
    for item, value in zip(data["inertias"], J):
        item["inertia"] = float(value)
    for item, value in zip(data["planetary_sets"], k):
        item["k"] = float(value)
    for gear in data["gears"].values():   # other k, other ratios
        gear.pop("ratio", None)
    return data, J, k


@pytest.mark.parametrize("seed", range(10))
def test_mass_matrix_equals_paper(six_speed_dict, seed):
    data, J, k = randomized(six_speed_dict, np.random.default_rng(seed))
    gb = gearbox_from_dict(data)
    np.testing.assert_allclose(gb.M, paper_mass_matrix(J, *k), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_single_lock_torques_equal_table_1(six_speed_dict, seed):
    rng = np.random.default_rng(100 + seed)
    data, J, k = randomized(six_speed_dict, rng)
    gb = gearbox_from_dict(data)
    table = ModeTable(gb, 1e-3)
    Q = rng.uniform(-5000.0, 5000.0, size=4)
    l1, l2, l4 = paper_multipliers(gb.M, Q, k[0], k[1], k[2])
    F1, F2, F4 = (gb.clutch_index(c) for c in ("F1", "F2", "F4"))
    T = {c: table.mode(1 << c).R @ Q for c in (F1, F2, F4)}
    assert T[F1][F1] == pytest.approx(-l1, rel=1e-10)
    assert T[F2][F2] == pytest.approx(-l2, rel=1e-10)
    assert T[F4][F4] == pytest.approx(k[1] * k[2] * l4, rel=1e-10)


def test_every_gear_ratio_matches_table(six_speed):
    for gear, nominal in six_speed.nominal_ratios.items():
        ratio = six_speed.ratio(gear)
        if gear == GEAR_NEUTRAL:
            assert ratio is None
        else:
            assert ratio == pytest.approx(nominal, rel=3e-4), f"gear {gear}"


def test_derived_generalized_speeds_without_hint(six_speed_dict):
    data = copy.deepcopy(six_speed_dict)
    del data["generalized_speeds"]
    gb = gearbox_from_dict(data)
    assert np.linalg.matrix_rank(gb.S) == 4
    np.testing.assert_allclose(gb.constraints @ gb.S, 0.0, atol=1e-12)
    for gear, nominal in gb.nominal_ratios.items():
        if nominal is not None:
            assert gb.ratio(gear) == pytest.approx(nominal, rel=3e-4)


def test_constraints_annihilate_speed_map(six_speed):
    np.testing.assert_allclose(six_speed.constraints @ six_speed.S, 0.0, atol=1e-12)
    np.testing.assert_allclose(six_speed.M, six_speed.M.T)
    assert np.all(np.linalg.eigvalsh(six_speed.M) > 0)


def test_a_large_box_builds_its_modes_on_first_use_and_runs_the_same(six_speed_dict):
    """Four extra brakes (10 elements, 1024 modes) that never get pressure: the modes are built
    as the run visits them, and the run equals the six-speed's exactly."""
    from pgbox_sim.model.modes import EAGER_MODES_MAX_CLUTCHES
    from pgbox_sim.model.simulator import GearboxSimulator
    data = copy.deepcopy(six_speed_dict)
    data["clutches"] += [{"name": f"X{j}", "kind": "brake", "inertia": f"J{j + 2}", "c_F": 0.1}
                         for j in range(4)]
    big, small = gearbox_from_dict(data), gearbox_from_dict(six_speed_dict)
    assert big.n_clutches == 10 > EAGER_MODES_MAX_CLUTCHES
    sims = [GearboxSimulator(gb, 1e-3) for gb in (big, small)]
    for sim, gb in zip(sims, (big, small)):
        p = [1e6 if i in gb.gears[3] else 0.0 for i in range(gb.n_clutches)]
        sim.reset(3, 180.0, pressures=p, load_torque=4000.0)
    assert len(sims[0].modes._modes) < 8                     # not 1024
    for k in range(600):
        f1, f2 = (1e6 * min(1.0, k / 200.0), 1e6 * max(0.0, 1.0 - k / 100.0))
        sims[0].step([f1, f2, 0, 1e6, 0, 0, 0, 0, 0, 0])
        sims[1].step([f1, f2, 0, 1e6, 0, 0])
        assert sims[0].speeds == sims[1].speeds
    assert [e[1:3] for e in sims[0].events] == [e[1:3] for e in sims[1].events] != []
    assert len(sims[0].modes._modes) < 8
