"""The gearbox as data: topology, inertias, clutches, gear table, and what follows from them.

A :class:`Gearbox` is read from a gearbox file by :mod:`pgbox_sim.model.gearbox_file`; it holds,
derived with no knowledge of any particular gearbox:

* the planetary constraint matrix ``C`` (one Willis equation per set,
  ``w_sun - k*w_ring - (1-k)*w_carrier = 0``),
* a set of independent generalized speeds ``q`` (the configured ones, checked for rank, or a
  greedy choice) and ``S = dw/dq`` with ``w = S q``,
* the mass matrix ``M = S^T diag(J) S`` [kg*m^2],
* the clutch Jacobians ``G`` (row ``g_i = ds_i/dq``), the shaft row ``h`` (``w_from - w_to = h q``),
  the input and output rows.

Reference: N. N. Gorbatenko, "Application of Lagrange equations with undetermined multipliers to
modelling the motion of a planetary gearbox", 2018 (eqs. 1, 4-8, 13-15, 26, 29, 30).
"""
from dataclasses import dataclass

import numpy as np

from .validate import ConfigError

#: Gear ids of the special gears of a gear table.
GEAR_NEUTRAL = 0
GEAR_REVERSE = -1

RANK_TOL = 1e-9  # relative singular-value tolerance for rank decisions


def gear_id(key, field):
    """Map a gear-table key (``N``, ``R`` or an integer >= 1) to its integer id."""
    text = str(key).strip().upper()
    if text == "N":
        return GEAR_NEUTRAL
    if text == "R":
        return GEAR_REVERSE
    try:
        gid = int(text)
    except ValueError:
        raise ConfigError(f"{field}: gear {key!r} is not N, R or a forward gear number") from None
    if gid < 1:
        raise ConfigError(f"{field}: forward gear numbers start at 1, got {key!r}")
    return gid


def gear_label(gid):
    """Inverse of :func:`gear_id`: ``0 -> 'N'``, ``-1 -> 'R'``, ``3 -> '3'``."""
    return {GEAR_NEUTRAL: "N", GEAR_REVERSE: "R"}.get(gid, str(gid))


def shift_label(from_gear, to_gear):
    """``'3->4'``, ``'N->R'``; an unknown `from_gear` (None) is ``'?'``."""
    return f"{'?' if from_gear is None else gear_label(from_gear)}->{gear_label(to_gear)}"


@dataclass(frozen=True)
class FrictionLaw:
    """Friction of the clutch discs (eqs. 26 and 30).

    mu_d(w) = a + b*exp(-c*radius*|w|) with w the slip [rad/s]; static capacity uses mu_static.
    """

    mu_static: float
    a: float
    b: float
    c: float
    radius: float  # equivalent disc radius [m]
    slip_threshold: float  # eps of the lock test [rad/s]

    @property
    def decay(self):
        """The exponent factor c*radius [s/rad] of mu_d."""
        return self.c * self.radius

    def mu_dynamic(self, slip):
        """Dynamic friction coefficient at slip speed `slip` [rad/s] (array or float)."""
        return self.a + self.b * np.exp(-self.decay * np.abs(slip))


@dataclass(frozen=True)
class TorqueCharacteristic:
    """Piecewise-linear torque of a speed, held constant outside its segments (eq. 29)."""

    below: float  # torque left of the first segment [N*m]
    segments: tuple  # ((w_from [rad/s], w_to [rad/s], offset [N*m], slope [N*m*s/rad]), ...)
    above: float  # torque right of the last segment [N*m]

    def __call__(self, speed):
        """Torque [N*m] at `speed` [rad/s] (a float; this sits in the real-time step)."""
        if speed < self.segments[0][0]:
            return self.below
        for w_from, w_to, offset, slope in self.segments:
            if speed <= w_to:
                return offset + slope * (speed - w_from)
        return self.above


@dataclass(frozen=True)
class Gearbox:
    """A planetary gearbox with lumped inertias, an elastic shaft and friction elements.

    Attributes are read-only numpy arrays; shapes use ``nw`` inertias, ``n`` generalized speeds
    and ``nc`` clutches.
    """

    name: str
    inertia_names: tuple
    inertia: np.ndarray  # (nw,) [kg*m^2]
    constraints: np.ndarray  # C, (nsets, nw): C w = 0
    set_names: tuple
    generalized: tuple  # indices into the inertias of the generalized speeds q
    S: np.ndarray  # (nw, n): w = S q
    M: np.ndarray  # (n, n) [kg*m^2]
    clutch_names: tuple
    clutch_kinds: tuple  # 'clutch' or 'brake'
    clutch_members: tuple  # ((a, b) or (a,)) inertia indices
    c_F: np.ndarray  # (nc,) [m^3]
    G: np.ndarray  # (nc, n): slip = G q
    shaft_names: tuple  # (from, to) inertia names, or () without a shaft
    shaft_row: np.ndarray  # h, (n,): w_from - w_to = h q (zeros without a shaft)
    stiffness: float  # c [N*m/rad]
    damping: float  # mu [N*m*s/rad]
    input_index: int
    output_index: int
    friction: FrictionLaw
    gears: dict  # gear id -> frozenset of clutch indices
    nominal_ratios: dict  # gear id -> ratio from the table (or None)
    input_characteristic: TorqueCharacteristic

    @property
    def n_speeds(self):
        """Number of generalized speeds (degrees of freedom with every clutch open)."""
        return self.S.shape[1]

    @property
    def n_clutches(self):
        """Number of friction elements."""
        return len(self.clutch_names)

    @property
    def input_row(self):
        """Row ``S[input]``: w_input = input_row @ q."""
        return self.S[self.input_index]

    @property
    def output_row(self):
        """Row ``S[output]``: w_output = output_row @ q."""
        return self.S[self.output_index]

    def clutch_index(self, clutch):
        """Index of clutch `clutch` (a name), or raise ConfigError naming the known ones."""
        try:
            return self.clutch_names.index(clutch)
        except ValueError:
            raise ConfigError(f"unknown clutch {clutch!r} (this gearbox has "
                              f"{', '.join(self.clutch_names)})") from None

    def gear_of(self, locked):
        """Gear id whose closed set equals the locked set `locked` (iterable of indices), or None."""
        key = frozenset(locked)
        for gid, closed in self.gears.items():
            if closed == key:
                return gid
        return None

    def rigid_speed_basis(self, locked):
        """Null-space basis (n, d) of the speeds with clutches `locked` closed and a rigid shaft."""
        rows = [self.G[i] for i in sorted(locked)]
        if self.shaft_names:
            rows.append(self.shaft_row)
        if not rows:
            return np.eye(self.n_speeds)
        return null_space(np.vstack(rows))

    def ratio(self, gear):
        """Speed ratio w_input/w_output of gear id `gear` with a rigid shaft.

        Returns None where the gear leaves more than one degree of freedom (neutral).
        """
        basis = self.rigid_speed_basis(self.gears[gear])
        if basis.shape[1] != 1:
            return None
        w_in = self.input_row @ basis[:, 0]
        w_out = self.output_row @ basis[:, 0]
        if abs(w_out) < RANK_TOL * max(abs(w_in), 1.0):
            return np.inf
        return float(w_in / w_out)

    def kinetic_energy(self, q):
        """Kinetic energy 1/2 q^T M q [J] for generalized speeds `q` (n,) or (k, n)."""
        q = np.asarray(q)
        return 0.5 * np.einsum("...i,ij,...j->...", q, self.M, q)


def null_space(A):
    """Orthonormal basis of the null space of `A` (scipy-free, SVD with a relative tolerance)."""
    _, s, vt = np.linalg.svd(A)
    tol = RANK_TOL * (s[0] if s.size else 1.0)
    rank = int(np.sum(s > tol))
    return vt[rank:].T.copy()
