"""The STL parser and monitor (analysis/stl.py): closed forms on signals whose robustness is
known by hand, the O(n) sliding extremes against brute force, the ARCH-COMP AT formulas
against an independent monitor (RTAMT, a test dependency) at 100 Hz, and malformed formulas
named by position."""
import math

import numpy as np
import pytest
import rtamt

from pgbox_sim.analysis import stl


def rho(text, dt=0.01, **signals):
    return stl.robustness(stl.parse(text), {k: np.asarray(v, float) for k, v in signals.items()},
                          dt)


def test_predicates_and_connectives_by_hand():
    x, y = np.array([1.0, 4.0, 7.0]), np.array([3.0, 3.0, 9.0])
    np.testing.assert_array_equal(rho("x < 5", x=x), [4.0, 1.0, -2.0])
    np.testing.assert_array_equal(rho("5 > x", x=x), [4.0, 1.0, -2.0])      # flipped
    np.testing.assert_array_equal(rho("abs(x) >= 2", x=-x), [-1.0, 2.0, 5.0])
    np.testing.assert_array_equal(rho("x < 5 and y > 2", x=x, y=y), [1.0, 1.0, -2.0])
    np.testing.assert_array_equal(rho("x < 5 or y > 8", x=x, y=y), [4.0, 1.0, 1.0])
    np.testing.assert_array_equal(rho("not x < 5", x=x), [-4.0, -1.0, 2.0])
    np.testing.assert_array_equal(rho("x > 3 -> y > 2", x=x, y=y), [2.0, 1.0, 7.0])
    gear = np.array([1.0, 2.0, np.nan, 3.0])
    np.testing.assert_array_equal(rho("gear == 2", gear=gear), [-0.5, 0.5, -0.5, -0.5])
    np.testing.assert_array_equal(rho("gear != 2", gear=gear), [0.5, -0.5, 0.5, 0.5])
    assert rho("x < 5", x=[np.nan])[0] == -math.inf and rho("x > 5", x=[np.nan])[0] == -math.inf


def test_temporal_operators_on_a_ramp_in_closed_form():
    """x = t on [0, 1] s at 10 ms: G[a,b](x < c) at t is c - (t + b), cut at the end;
    F[a,b](x > c) is (t + b) - c; a window wholly past the end is +inf for G, -inf for F."""
    t = np.round(np.arange(101) * 0.01, 12)
    g = rho("G[0.1,0.3](x < 2)", x=t)
    np.testing.assert_allclose(g[:70], 2.0 - np.minimum(t[:70] + 0.3, 1.0), atol=1e-12)
    np.testing.assert_allclose(g[70:91], 1.0, atol=1e-12)     # cut at the last sample, x = 1
    assert np.all(g[91:] == math.inf)                        # t + 0.1 past 1 s: no sample
    f = rho("F[0.1,0.3](x > 0.5)", x=t)
    np.testing.assert_allclose(f[:70], np.minimum(t[:70] + 0.3, 1.0) - 0.5, atol=1e-12)
    assert np.all(f[91:] == -math.inf)
    assert stl.parse("G[0,30](F[0.001,0.1] G[0,2.5] gear == 2)").horizon == pytest.approx(32.6)


def test_until_waits_for_psi_while_phi_held_before_it():
    """phi U[0.02,0.05] psi at 10 ms: psi's best sample in the window, each capped by phi's
    least over the samples before it."""
    phi = np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.0, -1.0, -2.0])
    psi = np.array([-9.0, -9.0, -9.0, 6.0, -9.0, 7.0, -9.0, -9.0])
    got = rho("phi > 0 U[0.02,0.05] psi > 0", phi=phi, psi=psi)
    # at 0: j = 3 gives min(6, least of phi[0..2] = 3) = 3, j = 5 gives min(7, 1) = 1;
    # at 2 (j = 4..7): only j = 5, min(7, least of phi[2..4] = 1) = 1
    assert got[0] == 3.0 and got[1] == 3.0 and got[2] == 1.0
    brute = [max((min(psi[j], min(phi[k:j], default=math.inf))
                  for j in range(k + 2, min(8, k + 6))), default=-math.inf) for k in range(8)]
    np.testing.assert_array_equal(got, brute)


@pytest.mark.parametrize("seed", range(6))
def test_sliding_extremes_are_the_brute_force_ones(seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=int(rng.integers(1, 400)))
    lo = int(rng.integers(0, 50))
    hi = lo + int(rng.integers(0, 120))
    for least in (True, False):
        got = stl.window_extreme(x, lo, hi, least)
        pick = min if least else max
        want = [pick(x[k + lo:k + hi + 1], default=math.inf if least else -math.inf)
                for k in range(len(x))]
        np.testing.assert_array_equal(got, want)


# ARCH-COMP's AT requirements (speed [mph], rpm, gear), ours against RTAMT's syntax for each
GEAR = "(gear >= {lo} and gear <= {hi})"   # RTAMT's gear == i: 0.5 - |gear - i|, the same
AT = {
    "AT1": ("G[0,20](speed < 120)", "always[0,20](speed < 120)"),
    "AT2": ("G[0,10](rpm < 4750)", "always[0,10](rpm < 4750)"),
    **{f"AT5{i}": (f"G[0,30]((gear != {i} and F[0.001,0.1] gear == {i}) -> "
                   f"F[0.001,0.1] G[0,2.5] gear == {i})",
                   f"always[0,30](((gear < {i - 0.5} or gear > {i + 0.5}) and "
                   f"eventually[0.01,0.1]{GEAR.format(lo=i - 0.5, hi=i + 0.5)}) -> "
                   f"eventually[0.01,0.1] always[0,2.5]{GEAR.format(lo=i - 0.5, hi=i + 0.5)})")
       for i in range(1, 5)},
    **{f"AT6{k}": (f"G[0,30](rpm < 3000) -> G[0,{T}](speed < {v})",
                   f"always[0,30](rpm < 3000) -> always[0,{T}](speed < {v})")
       for k, T, v in (("a", 4, 35), ("b", 8, 50), ("c", 20, 65))},
}
AT["AT6abc"] = tuple(" and ".join(f"({AT[f'AT6{k}'][j]})" for k in "abc") for j in (0, 1))


def _drive(seed, n=3001, dt=0.01):
    """A drive of the AT model's signals at 100 Hz: speed and rpm wandering, gear 1..4."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    speed = np.clip(80.0 + 50.0 * np.sin(t / 4.0 + seed) + np.cumsum(rng.normal(0.0, 0.8, n)),
                    0.0, None)
    rpm = 3200.0 + 1800.0 * np.sin(t / 3.0 + seed) + rng.normal(0.0, 150.0, n)
    gear = np.clip(np.round(2.5 + 1.6 * np.sin(t / 1.7 + seed) + rng.normal(0, 0.25, n)), 1, 4)
    return t, {"speed": speed, "rpm": rpm, "gear": gear}


@pytest.mark.parametrize("name", sorted(AT))
def test_the_at_formulas_agree_with_rtamt_at_100_hz(name):
    ours, theirs = AT[name]
    for seed in (0, 1):
        t, signals = _drive(seed)
        mine = stl.robustness(stl.parse(ours, signals), signals, 0.01)
        spec = rtamt.StlDiscreteTimeSpecification()
        for v in signals:
            spec.declare_var(v, "float")
        spec.spec = theirs
        spec.set_sampling_period(10, "ms", 0.1)
        spec.parse()
        ref = np.array([v for _, v in spec.evaluate(
            {"time": t.tolist(), **{k: v.tolist() for k, v in signals.items()}})])
        assert ref.shape == mine.shape
        np.testing.assert_array_equal(mine, ref)   # the same operations: to the last bit
        # the requirement is met at some samples and broken at others: both signs compared
        assert (mine > 0.0).any() and ((mine < 0.0).any() or name.startswith("AT6")), name


@pytest.mark.parametrize("text, position, words", [
    ("G[0,20](vehicle_sped < 53.6)", 8, "'vehicle_sped' is not a state field (nearest: "
                                        "vehicle_speed)"),
    ("G[0,20](vehicle_speed < )", 24, "expected a number"),
    ("G[20,0](vehicle_speed < 1)", 1, "interval [20,0]"),
    ("G[0,20](vehicle_speed < 1", 25, "expected ')'"),
    ("vehicle_speed < 1 and", 21, "expected a state field"),
    ("vehicle_speed ~ 1", 14, "'~' is not part of a formula"),
    ("abs(vehicle_speed) == 2", 19, "compares a whole-numbered signal"),
    ("vehicle_speed < 1 vehicle_speed", 18, "after a whole formula"),
])
def test_a_malformed_formula_names_its_position(text, position, words):
    with pytest.raises(stl.FormulaError) as err:
        stl.parse(text, {"vehicle_speed", "gear"})
    assert err.value.position == position, str(err.value)
    assert words in str(err.value) and str(err.value).startswith(f"position {position}:")
