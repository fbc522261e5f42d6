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
#: Gear ids of variant gears (a second way to hold a forward gear, e.g. ``1E``, 1st with engine
#: braking) are given by the gearbox file in table order from here on (64, 65, ...), so that
#: every gear id fits the int8 of the messages.
GEAR_VARIANT_BASE = 64
MAX_FORWARD_GEARS = 30
MAX_REVERSE_GEARS = 9

#: The member name of the housing (speed 0) in planetary sets and elements.
GROUND = "ground"

RANK_TOL = 1e-9  # relative singular-value tolerance for rank decisions


def gear_id(key, field):
    """Map a standard gear-table key to its integer id: ``N`` 0, ``R`` (``R1``) -1, ``R2`` -2,
    ``3`` 3. Variant keys such as ``1E`` are numbered by the gearbox file
    (:data:`GEAR_VARIANT_BASE`); here they raise :class:`ConfigError`."""
    text = str(key).strip().upper()
    if text == "N":
        return GEAR_NEUTRAL
    if text in ("R", "R1"):
        return GEAR_REVERSE
    if text[:1] == "R" and text[1:].isdigit():
        k = int(text[1:])
        if not 1 <= k <= MAX_REVERSE_GEARS:
            raise ConfigError(f"{field}: reverse gears are R, R2 .. R{MAX_REVERSE_GEARS}, "
                              f"got {key!r}")
        return -k
    try:
        gid = int(text)
    except ValueError:
        raise ConfigError(f"{field}: gear {key!r} is not N, R, R2.., a forward gear number or "
                          "a variant of one (such as 1E)") from None
    if not 1 <= gid <= MAX_FORWARD_GEARS:
        raise ConfigError(f"{field}: forward gear numbers run from 1 to {MAX_FORWARD_GEARS}, "
                          f"got {key!r}")
    return gid


def variant_of(key):
    """The forward gear number of a variant key (``'1E'`` -> 1), or None if `key` is no
    variant key (a digit run followed by letters)."""
    text = str(key).strip().upper()
    digits = text.rstrip("ABCDEFGHIJKLMNOPQRSTUVWXYZ")
    if digits and digits != text and digits.isdigit() and int(digits) >= 1:
        return int(digits)
    return None


def gear_label(gid):
    """Inverse of :func:`gear_id` for the standard ids: ``0 -> 'N'``, ``-1 -> 'R'``,
    ``-2 -> 'R2'``, ``3 -> '3'``; a variant id without its gearbox is ``'#64'``
    (:meth:`Gearbox.label` knows its key)."""
    if gid == GEAR_NEUTRAL:
        return "N"
    if gid == GEAR_REVERSE:
        return "R"
    if gid < 0:
        return f"R{-gid}"
    if gid >= GEAR_VARIANT_BASE:
        return f"#{gid}"
    return str(gid)


def shift_label(from_gear, to_gear, gearbox=None):
    """``'3->4'``, ``'N->R'``; an unknown `from_gear` (None) is ``'?'``. With `gearbox`,
    variant gears by their keys (``'1E->2'``)."""
    label = gear_label if gearbox is None else gearbox.label
    return f"{'?' if from_gear is None else label(from_gear)}->{label(to_gear)}"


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
class Compliance:
    """A torsional spring and damper between two members beyond the gearbox's own shaft (a
    driveline's half-shafts, a tyre's tread): its torque state is one more state of the model,
    as the shaft's elastic torque Mc is (docs/model.md section 10)."""

    name: str
    members: tuple       # (from, to) inertia names
    row: np.ndarray      # (n,): w_from - w_to = row q
    stiffness: float     # [N*m/rad]
    damping: float       # [N*m*s/rad]
    # the torque reported over the model's (its members reflected through a ratio: the final
    # drive i, a half-shaft torque given at the wheels)
    torque_factor: float = 1.0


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
    set_members: tuple  # per set {'sun'|'ring'|'carrier': inertia index or None (housing)}
    generalized: tuple  # indices into the inertias of the generalized speeds q
    S: np.ndarray  # (nw, n): w = S q
    M: np.ndarray  # (n, n) [kg*m^2]
    clutch_names: tuple  # every element: friction clutches and brakes, one-way clutches
    clutch_kinds: tuple  # 'clutch', 'brake' or 'one_way'
    clutch_members: tuple  # ((a, b) or (a,)) inertia indices (a brake's second is the housing)
    c_F: np.ndarray  # (nc,) [m^3]; 0 for a one-way clutch (no pressure, no capacity)
    free_direction: tuple  # per element: +1/-1 the slip a one-way clutch lets pass, 0 friction
    G: np.ndarray  # (nc, n): slip = G q
    element_rows: np.ndarray  # D, (nc, nw): slip = D w (G = D S)
    shaft_names: tuple  # (from, to) inertia names, or () without a shaft
    shaft_row: np.ndarray  # h, (n,): w_from - w_to = h q (zeros without a shaft)
    stiffness: float  # c [N*m/rad]
    damping: float  # mu [N*m*s/rad]
    input_index: int
    output_index: int
    friction: FrictionLaw
    gears: dict  # gear id -> frozenset of element indices (closed in that gear)
    nominal_ratios: dict  # gear id -> ratio from the table (or None)
    input_characteristic: TorqueCharacteristic
    gear_keys: dict = None  # gear id -> its key in the file (variants: '1E'); None: standard
    # external torques beyond input and load (a torque converter's pump and turbine torques):
    # one row over the inertias each, the direction in which the torque acts (w-space)
    extra_torque_rows: tuple = ()
    # a powertrain around the box (docs/model.md section 8): the member the input torque acts
    # on (the engine; None: the input), elements outside the gear table (the converter's
    # lock-up clutch, the service brake), and those taken as locked for ratios (the lock-up)
    drive_index: int = None
    auxiliary: tuple = ()
    lockup: tuple = ()
    # a driveline (docs/model.md section 10): the compliances after the shaft (their states
    # follow Mc in x), the member the load torque acts on (None: the output), and for each
    # extra torque the compliance whose state it drives instead of a member (-1: none)
    compliances: tuple = ()
    load_index: int = None
    extra_rates: tuple = ()

    @property
    def n_compliances(self):
        """Number of torque states in x: the shaft's Mc (zero without a shaft) and one per
        :class:`Compliance`."""
        return 1 + len(self.compliances)

    @property
    def held_compliances(self):
        """Indices into :attr:`compliance_rows` of the compliances there are (the shaft's, 0,
        only with a shaft): what a rigid start and the gear ratios hold at zero deflection."""
        return tuple(([0] if self.shaft_names else []) + list(range(1, self.n_compliances)))

    @property
    def compliance_rows(self):
        """(k, n): row j gives the deflection rate of compliance j (0: the shaft) from q."""
        return np.vstack([self.shaft_row, *(c.row for c in self.compliances)])

    @property
    def compliance_stiffness(self):
        """(k,) [N*m/rad], the shaft's first."""
        return np.array([self.stiffness, *(c.stiffness for c in self.compliances)])

    @property
    def compliance_damping(self):
        """(k,) [N*m*s/rad], the shaft's first."""
        return np.array([self.damping, *(c.damping for c in self.compliances)])

    @property
    def load_row(self):
        """Row ``S[load]``: the speed of the member the load torque acts on (the output, or a
        driveline's vehicle body)."""
        return self.S[self.output_index if self.load_index is None else self.load_index]

    @property
    def drive(self):
        """Index of the member the input torque acts on (the engine, or the input)."""
        return self.input_index if self.drive_index is None else self.drive_index

    @property
    def drive_row(self):
        """Row ``S[drive]``: the speed of the member the input torque acts on."""
        return self.S[self.drive]

    @property
    def one_way(self):
        """Indices of the one-way clutches."""
        return tuple(i for i, f in enumerate(self.free_direction) if f)

    @property
    def friction_elements(self):
        """Indices of the friction clutches and brakes (the elements that take pressure)."""
        return tuple(i for i, f in enumerate(self.free_direction) if not f)

    @property
    def commanded_elements(self):
        """Indices of the elements a transmission controller commands pressures to: the
        friction elements, the lock-up clutch included, not the service brake."""
        return tuple(i for i in self.friction_elements
                     if i not in self.auxiliary or i in self.lockup)

    def label(self, gid):
        """The gear-table key of gear id `gid` (``'N'``, ``'R'``, ``'3'``, ``'1E'``)."""
        if self.gear_keys and gid in self.gear_keys:
            return self.gear_keys[gid]
        return gear_label(gid)

    def gear_by_label(self, key):
        """Gear id of gear-table key `key` (``'1E'``, ``'R'``, ``3``), or None if no such gear."""
        text = str(key).strip().upper()
        for gid in self.gears:
            if self.label(gid).upper() == text:
                return gid
        return None

    def base_gear(self, gid):
        """The gear number of `gid`: itself for 1..n, N and R; a variant's forward gear
        (``1E`` -> 1)."""
        if self.gear_keys and gid in self.gear_keys:
            return variant_of(self.gear_keys[gid])
        return gid

    @property
    def forward_gears(self):
        """Ids of the forward gears 1..n (no variants), ascending (a list of its own)."""
        cache = self.__dict__.get("_forward_gears")
        if cache is None:   # (frozen: not a field; a controller asks every tick)
            cache = self.__dict__["_forward_gears"] = tuple(
                sorted(g for g in self.gears if 1 <= g < GEAR_VARIANT_BASE))
        return list(cache)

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
        """Gear id engaged with the elements `locked` (iterable of indices) locked, or None.

        A gear is engaged when all of its closed elements are locked and no friction element
        outside them is: a one-way clutch locked beside them (1st with engine braking, carried
        by the brake and the freewheel at once) does not change the gear. Where two gears
        match, the one with more closed elements.
        """
        key = frozenset(locked) - frozenset(self.auxiliary)
        best, size = None, -1
        free = self.free_direction
        for gid, closed in self.gears.items():
            if closed <= key and len(closed) > size and \
                    all(free[i] or i in closed for i in key):
                best, size = gid, len(closed)
        return best

    def rigid_speed_basis(self, locked):
        """Null-space basis (n, d) of the speeds with clutches `locked` closed and a rigid shaft
        (and a converter's lock-up clutch closed: ratios are those of the gearbox)."""
        rows = [self.G[i] for i in sorted(set(locked) | set(self.lockup))]
        rows += list(self.compliance_rows[list(self.held_compliances)])
        if not rows:
            return np.eye(self.n_speeds)
        return null_space(np.vstack(rows))

    def ratio(self, gear):
        """Speed ratio w_input/w_output of gear id `gear` with a rigid shaft.

        Returns None where the gear leaves more than one degree of freedom (neutral).
        Each gear's is worked out once (an SVD) and kept: a controller asks every tick.
        """
        cache = self.__dict__.get("_ratio_cache")   # (frozen: not a field)
        if cache is None:
            cache = self.__dict__["_ratio_cache"] = {}
        if gear not in cache:
            basis = self.rigid_speed_basis(self.gears[gear])
            if basis.shape[1] != 1:
                cache[gear] = None
            else:
                w_in = self.input_row @ basis[:, 0]
                w_out = self.output_row @ basis[:, 0]
                cache[gear] = (np.inf if abs(w_out) < RANK_TOL * max(abs(w_in), 1.0)
                               else float(w_in / w_out))
        return cache[gear]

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
