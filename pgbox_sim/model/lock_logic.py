"""Clutch lock and unlock: which clutches are locked, which way the slipping ones rub, where
inside a step the locked set changes, and what it changes to (docs/model.md section 3).

:class:`ClutchLocks` keeps the discrete state of the friction elements (the locked set as a
bitmask, the friction direction of each slipping clutch, whether it may lock) and does the two
jobs of the event logic:

* :meth:`ClutchLocks.locate`: from the start and the trial end of a step, the earliest fraction
  of the step at which a slip reaches zero (a lock candidate) or a reaction reaches the static
  capacity (a breakaway), by linear interpolation;
* :meth:`ClutchLocks.resolve`: at one instant, make the locked set consistent: unlock the most
  overloaded clutch first, then test lock candidates in clutch order with the speeds projected
  M-orthogonally onto the enlarged constraint set, and repeat until nothing changes.

One-way clutches (freewheels) take part in the same logic with no pressure and no capacity:
one locks when its slip reaches zero coming from its free side and the reaction it would need
has the allowed sign (T <= 0 for ``free: positive``, T opposing positive slip); a locked one
unlocks the instant its reaction would change sign, before any friction element (as if its
capacity that way were zero).

The continuous state (speeds, shaft torque) and the torques belong to the simulator, which
hands :meth:`resolve` a function that evaluates the reactions of a state in a mode.
"""
import math

DIRECTION_DEADBAND = 1e-9  # |slip| [rad/s] below which the friction direction is kept
CAPACITY_MARGIN = 1e-9  # relative slack on |T| <= Ms, against round-off at the boundary
SAME_INSTANT = 1e-9  # events whose step fractions differ by less are simultaneous


class ClutchLocks:
    """Discrete state of the friction elements and the lock/unlock logic.

    Parameters
    ----------
    gearbox : Gearbox
        Clutch names, c_F [m^3], friction law (mu_s, slip threshold eps).
    modes : ModeTable
        Per-mode matrices (the M-orthogonal projection of each locked set).

    Attributes
    ----------
    mask : int
        The locked set (bit i: clutch i locked).
    mode : Mode
        Matrices of the locked set.
    direction : list of float
        Per clutch friction direction (+1/-1) used while it slips; updated in place (the
        simulator's friction reads the same list).
    armed : list of bool
        Per clutch: may it lock when its slip reaches zero (False right after breakaway, until
        its slip has left the eps band).
    events : list of tuple
        ``(t [s], clutch, 'lock'|'unlock', torque [N*m], capacity [N*m])`` in order.
    """

    def __init__(self, gearbox, modes):
        self.modes = modes
        self.names = gearbox.clutch_names
        self.nc = gearbox.n_clutches
        fr = gearbox.friction
        self.eps = fr.slip_threshold
        self._cap_per_pa = [c * fr.mu_static for c in gearbox.c_F.tolist()]  # [N*m/Pa]
        self.free = [float(f) for f in gearbox.free_direction]  # +1/-1 one-way, 0 friction
        self.one_way = gearbox.one_way
        self.direction = [f or 1.0 for f in self.free]
        self.armed = [True] * self.nc
        self.needed = [0.0] * self.nc   # |T| [N*m] it lacked capacity for when it was disarmed
        self.events = []
        self.set_mode(0)

    def reset(self, mask, slips):
        """Start in locked set `mask`; friction directions from `slips` [rad/s] (+1 at zero)."""
        self.direction[:] = [f or (-1.0 if s < -DIRECTION_DEADBAND else 1.0)
                             for f, s in zip(self.free, slips)]
        self.armed[:] = [True] * self.nc
        self.needed[:] = [0.0] * self.nc
        self.events = []
        self.set_mode(mask)

    def set_mode(self, mask):
        """Make `mask` the locked set."""
        self.mask = mask
        self.mode = self.modes.mode(mask)

    @property
    def capacity_per_pa(self):
        """Static capacity per pressure c_F*mu_s of each element [N*m/Pa] (0: one-way)."""
        return self._cap_per_pa

    def set_capacity_per_pa(self, i, value):
        """Element `i`'s static capacity per pressure [N*m/Pa] from now on (a fault's worn
        plates: :meth:`GearboxSimulator.set_capacity_factor
        <pgbox_sim.model.simulator.GearboxSimulator.set_capacity_factor>`)."""
        self._cap_per_pa[i] = value

    def capacity(self, i, pressure):
        """Static capacity c_F*mu_s*p [N*m] of clutch `i` at `pressure` [Pa] (0 for a one-way
        clutch: it carries only its reaction, in one direction)."""
        return self._cap_per_pa[i] * pressure

    # ---- within a step -------------------------------------------------------------------
    def locate(self, s0, T0, p0, s1, T1, p1):
        """Earliest event of a trial step, as a fraction of the step, and the clutches in it.

        Parameters
        ----------
        s0, T0, p0 : sequence of float
            Slips [rad/s], torques [N*m] and pressures [Pa] at the start of the step.
        s1, T1, p1 : sequence of float
            The same at the trial end of the step, in the current locked set.

        Returns
        -------
        theta : float
            Fraction of the step in [0, 1] at the event; 1.0 when nothing happens.
        candidates : set of int
            Open clutches whose slip reaches zero then: to test for locking.
        breakaway : set of int
            Locked clutches whose reaction reaches the capacity then (or lose pressure).
        """
        mask, armed, d, eps, cap = self.mask, self.armed, self.direction, self.eps, self._cap_per_pa
        free = self.free
        theta, cand, brk = 1.0, set(), set()
        for i in range(self.nc):
            if free[i]:
                th, is_lock = self._locate_one_way(i, mask >> i & 1, s0[i], T0[i], s1[i], T1[i])
                if th is None:
                    continue
            elif mask >> i & 1:  # unlock: the reaction reaches the capacity (or no pressure)
                m1 = abs(T1[i]) - cap[i] * p1[i] * (1.0 + CAPACITY_MARGIN)
                if m1 <= 0.0 and p1[i] > 0.0:
                    continue
                m0 = abs(T0[i]) - cap[i] * p0[i]
                th = m0 / (m0 - m1) if m0 < 0.0 < m1 else 0.0
                is_lock = False
            else:  # lock: an armed clutch with pressure whose slip reaches zero
                if not armed[i] or (p1[i] <= 0.0 and p0[i] <= 0.0):
                    continue
                a0, a1 = d[i] * s0[i], d[i] * s1[i]
                if a1 <= 0.0 < a0:  # the slip crossed zero inside the step
                    th = a0 / (a0 - a1)
                elif abs(a1) < eps and (abs(a1) < abs(a0) or p0[i] <= 0.0):
                    th = 1.0  # approaching zero within eps, or pressure rising at zero slip
                elif abs(a0) <= DIRECTION_DEADBAND and abs(a1) <= DIRECTION_DEADBAND:
                    th = 1.0  # held at zero slip by the other locks (a brake beside a freewheel)
                else:
                    continue
                is_lock = True
            if th < theta - SAME_INSTANT:
                theta, cand, brk = th, set(), set()
            if th <= theta + SAME_INSTANT:
                theta = min(theta, th)
                (cand if is_lock else brk).add(i)
        return theta, cand, brk

    def _locate_one_way(self, i, locked, s0, T0, s1, T1):
        """Event fraction of one-way clutch `i` in a trial step, and whether it is a lock;
        (None, False) when nothing happens to it."""
        f = self.free[i]
        if locked:  # unlocks when its reaction takes the free side's sign (T*f > 0)
            m0, m1 = T0 * f, T1 * f
            if m1 <= 0.0:
                return None, False
            return (m0 / (m0 - m1) if m0 < 0.0 else 0.0), False
        a0, a1 = f * s0, f * s1   # > 0: slipping on the free side
        if a1 <= 0.0 < a0:     # reaches zero from the free side inside the step
            return a0 / (a0 - a1), True
        if a1 < 0.0:           # on the blocked side (from zero slip): locks at once
            return 0.0, True
        if a1 < self.eps and a1 < a0:   # approaching zero within eps
            return 1.0, True
        if a0 <= DIRECTION_DEADBAND and a1 <= DIRECTION_DEADBAND:
            return 1.0, True   # held at zero slip (beside a brake): locks if the sign allows
        return None, False

    def follow_slips(self, slips, pressures):
        """After an accepted (sub)step: re-arm clutches whose slip left the eps band, or that
        are held at zero slip and now have the capacity they lacked, and take the friction
        direction of every slipping clutch from its slip [rad/s]."""
        eps, armed, d, free = self.eps, self.armed, self.direction, self.free
        for i in self.mode.free:
            if free[i]:
                continue   # a one-way clutch is always armed and slips its free way
            s = slips[i]
            if abs(s) >= eps or (not armed[i] and abs(s) <= DIRECTION_DEADBAND
                                 and self.capacity(i, pressures[i]) > self.needed[i]):
                armed[i] = True
            if abs(s) > DIRECTION_DEADBAND:
                d[i] = 1.0 if s > 0.0 else -1.0

    # ---- at an instant -------------------------------------------------------------------
    def resolve(self, t, x, pressures, reactions, candidates, breakaway=()):
        """Make the locked set consistent at instant `t` (docs/model.md section 3).

        Parameters
        ----------
        t : float
            The instant [s] (for the event records).
        x : list of float
            State (q, Mc) [rad/s, N*m] now.
        pressures : sequence of float
            Pressures now [Pa].
        reactions : callable
            ``reactions(x, mode)``: clutch torques [N*m] of state `x` in `mode` (reactions of
            the locked clutches; friction for the others), with the friction directions of
            :attr:`direction`.
        candidates : iterable of int
            Open clutches to test for locking.
        breakaway : iterable of int
            Locked clutches whose reaction was located at their capacity now: unlocked even if
            round-off leaves |T| a hair below it.

        Returns
        -------
        x : list of float
            The state after the changes (projected onto the constraints of each lock).
        changed : bool
            True if the locked set changed.
        """
        candidates, breakaway = set(candidates), set(breakaway)
        changed_any = False
        free = self.free
        for _ in range(4 * self.nc + 4):
            mask = self.mask
            T = reactions(x, self.mode)
            worst = self._most_overloaded(T, pressures, breakaway)
            if worst is not None:
                breakaway.discard(worst)
                self.set_mode(mask & ~(1 << worst))
                if not free[worst]:   # slips the way its reaction pushed; not armed until
                    self.direction[worst] = -1.0 if T[worst] < 0.0 else 1.0   # it leaves eps
                    self.armed[worst] = False   # (or, held at zero slip, gains capacity)
                    self.needed[worst] = abs(T[worst])
                self.events.append((t, self.names[worst], "unlock", T[worst],
                                    self.capacity(worst, pressures[worst])))
                changed_any = True
                continue
            locked_one = False
            for i in sorted(candidates):
                candidates.discard(i)
                if mask >> i & 1 or (not free[i] and pressures[i] <= 0.0):
                    continue
                trial = self.modes.mode(mask | 1 << i)
                n = len(trial.projection)
                x_try = (trial.projection @ x[:n]).tolist() + list(x[n:])
                T_try = reactions(x_try, trial)
                if free[i]:
                    holds = T_try[i] * free[i] <= 0.0   # the allowed sign (else a touch)
                else:
                    holds = abs(T_try[i]) <= self.capacity(i, pressures[i]) * (1.0 + CAPACITY_MARGIN)
                if holds:
                    x = x_try
                    self.set_mode(trial.mask)
                    self.events.append((t, self.names[i], "lock", T_try[i],
                                        self.capacity(i, pressures[i])))
                    locked_one = changed_any = True
                    break
                if not free[i]:
                    self.direction[i] = -1.0 if T_try[i] < 0.0 else 1.0
                    self.armed[i] = False
                    self.needed[i] = abs(T_try[i])
            if not locked_one:
                break
        return x, changed_any

    def _most_overloaded(self, T, pressures, breakaway):
        """The locked element to unlock first, or None: a one-way clutch whose reaction has the
        wrong sign (the largest such reaction first), else the friction element with the
        largest |T|/capacity above 1; elements in `breakaway` count as just above 1."""
        free = self.free
        wrong = [(T[i] * free[i], i) for i in self.mode.locked
                 if free[i] and (T[i] * free[i] > 0.0 or i in breakaway)]
        if wrong:
            return max(wrong)[1]
        worst, worst_ratio = None, 1.0 + CAPACITY_MARGIN
        for i in self.mode.locked:
            if free[i]:
                continue
            cap = self.capacity(i, pressures[i])
            ratio = math.inf if cap <= 0.0 else abs(T[i]) / cap
            if i in breakaway:
                ratio = max(ratio, worst_ratio * (1.0 + 1e-12))
            if ratio > worst_ratio:
                worst, worst_ratio = i, ratio
        return worst
