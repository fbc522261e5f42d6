"""Clutch-to-clutch shift logic of the example controller (no ROS).

A shift from gear A to gear B of the gear table swaps the elements closed in A only
(off-going) for those closed in B only (on-coming); elements closed in both stay at holding
pressure. The shift map comes from the gear table (:func:`pgbox_sim.model.gear_analysis.
shift_kind`): single swaps (3->4: F2 out, F1 in), double swaps (2->3: F1, F5 out; F2, F4 in),
freewheel shifts (3HP22 1->2: only the 2nd brake is applied, the one-way clutch frees by
itself; 2->1: only the brake is released, the one-way clutch locks by itself), neutral and
engagement from neutral; any other pair is refused with the reason. One-way clutches take no
pressure: the logic commands the friction elements and watches the freewheels lock.

Phases, with times from the request:

``fill``     on-coming elements are filled to ``fill_pressure``; off-going drop to
             ``off_going_level``.
``torque``   over ``torque_phase_time`` the off-going ramp to 0 Pa and the on-coming ramp to
             ``torque_phase_pressure``: the torque moves from one path to the other.
``inertia``  each on-coming element still slipping is closed-loop controlled on its measured
             slip: a PI law pulls |slip| along a straight line to zero over
             ``inertia_phase_time``.
``lock``     an on-coming element that has locked ramps to ``holding_pressure`` over
             ``lock_ramp_time``.
``done``     every on-coming element is locked, its ramp finished and the locked set is gear B.
``failed``   not done within ``timeout``: the on-coming elements are put at holding pressure
             (a harsh but safe end in gear B) and the shift is reported as failed.
"""
from dataclasses import dataclass, fields

from ..model.gear_analysis import NOT_POSSIBLE, shift_kind
from ..model.gearbox import GEAR_NEUTRAL, shift_label
from ..model.validate import ConfigError


@dataclass(frozen=True)
class ShiftParams:
    """Pressure levels [Pa], times [s], gains and safety limits of the shift logic."""

    holding_pressure: float = 1.0e6       # [Pa] closed elements of a gear
    fill_pressure: float = 0.10e6         # [Pa] on-coming after fill (just touching)
    fill_time: float = 0.03               # [s]
    off_going_level: float = 0.30e6       # [Pa] off-going at the end of fill
    torque_phase_pressure: float = 0.35e6  # [Pa] on-coming at the end of the torque phase
    torque_phase_time: float = 0.08       # [s]
    inertia_phase_time: float = 0.30      # [s] time to pull the slip to zero
    slip_gain: float = 4.0e3              # [Pa/(rad/s)] P gain on slip error
    slip_integral_gain: float = 4.0e4     # [Pa/rad] I gain on slip error
    max_shift_pressure: float = 1.0e6     # [Pa] on-coming limit while slipping
    lock_ramp_time: float = 0.10          # [s] on-coming from lock to holding pressure
    timeout: float = 2.0                  # [s] from the request
    max_input_speed: float = 240.0        # [rad/s] a shift must not take the input above
    min_input_speed: float = 0.0          # [rad/s] an upshift must not take the input below
                                          # (lugging); 0: no limit
    max_reverse_speed: float = 2.0        # [rad/s] |w_output| limit to engage or leave R
    max_skip: float = 0.0                 # most forward gears one shift may jump (3: 8->5,
                                          # not 8->4); 0: any
    # a real plant (hydraulics, engine, converter): each off by default
    fast_fill_pressure: float = 0.0       # [Pa] fast-fill pulse of the on-coming (0: none) ...
    fast_fill_time: float = 0.0           # [s] ... for this long, then fill_pressure (just
                                          # above the kiss point) for the rest of fill_time
    torque_reduction_fraction: float = 0.0  # of the engine torque, asked off in the inertia
                                          # phase of power-on upshifts (0: none)
    # anti-shuffle (active damping of the driveline's first mode through the torque request):
    # for anti_shuffle_time [s] after the lock of a power-on upshift, a reduction of
    # anti_shuffle_gain [N*m per rad/s] x the output speed's swing above its trend (a first-
    # order low pass of anti_shuffle_filter [s]); 0 gain: off
    anti_shuffle_gain: float = 0.0
    anti_shuffle_time: float = 1.0
    anti_shuffle_filter: float = 0.1
    tcc_min_gear: float = 0.0             # lock-up from this gear on (0: never)
    tcc_on_speed: float = 0.0             # [m/s] lock-up above this vehicle speed ...
    tcc_off_speed: float = 0.0            # [m/s] ... released below this one, and for shifts
    tcc_pressure: float = 1.0e6           # [Pa] lock-up clutch held
    tcc_apply_time: float = 0.5           # [s] lock-up ramp from fill_pressure to tcc_pressure
    tcc_hold_in_upshifts: float = 0.0     # 1: the lock-up stays closed through upshifts from a
                                          # gear it is closed in (0: released for every shift)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not value == value or value < 0.0 \
                    or value == float("inf"):
                raise ConfigError(f"shift parameter {f.name}: expected a finite number >= 0, "
                                  f"got {value!r}")
        if self.fast_fill_time > self.fill_time:
            raise ConfigError(f"shift parameter fast_fill_time {self.fast_fill_time:g} s is longer "
                              f"than fill_time {self.fill_time:g} s")
        if self.fill_pressure > self.max_shift_pressure:
            raise ConfigError(f"shift parameter fill_pressure {self.fill_pressure:g} Pa is above "
                              f"max_shift_pressure {self.max_shift_pressure:g} Pa")


def refusal(gearbox, current, target, input_speed, output_speed, params, busy=None):
    """Why a request for gear `target` cannot be served now, or None if it can.

    Parameters
    ----------
    gearbox : Gearbox
    current : int or None
        Gear id the gearbox is in (None: no gear / in a shift).
    target : int
        Requested gear id (0 neutral, -1 reverse).
    input_speed, output_speed : float
        Measured speeds [rad/s].
    params : ShiftParams
    busy : str, optional
        Description of a shift in progress, if any.

    Returns
    -------
    str or None
    """
    if target not in gearbox.gears:
        known = ", ".join(gearbox.label(g) for g in sorted(gearbox.gears))
        return f"gear {target} is not in the gear table ({known})"
    if busy:
        return f"{busy} is in progress; request again when it has ended"
    if current is None:
        return "the gearbox is in no gear of the table (locked set unknown); reset it first"
    if target == current:
        return f"already in gear {gearbox.label(target)}"
    label = shift_label(current, target, gearbox)
    jump = abs(gearbox.base_gear(target) - gearbox.base_gear(current))
    if params.max_skip and current > 0 and target > 0 and jump > params.max_skip:
        return (f"{label} jumps {jump:g} gears (limit max_skip {params.max_skip:g}); shift "
                "in steps")
    reversing = (current < 0) != (target < 0) and GEAR_NEUTRAL not in (current, target)
    into_reverse = target < 0 and current == GEAR_NEUTRAL
    if (reversing or into_reverse) and abs(output_speed) > params.max_reverse_speed:
        return (f"{label} at output speed "
                f"{output_speed:.1f} rad/s: the direction of travel would reverse; "
                f"stop first (|w_output| <= {params.max_reverse_speed:g} rad/s)")
    kind = shift_kind(gearbox, current, target)
    if kind.kind == NOT_POSSIBLE:
        names = gearbox.clutch_names
        return (f"{label} is no shift of this box: off-going "
                f"{', '.join(names[i] for i in kind.off_going) or 'none'}, on-coming "
                f"{', '.join(names[i] for i in kind.on_coming) or 'none'} is neither a single or "
                "double swap nor a freewheel shift; shift through a gear between")
    ratio = gearbox.ratio(target)
    if ratio is not None and abs(ratio) != float("inf"):
        predicted = abs(ratio * output_speed)
        if predicted > params.max_input_speed:
            return (f"{label} at output speed "
                    f"{output_speed:.1f} rad/s would take the input to {predicted:.0f} rad/s "
                    f"(limit {params.max_input_speed:g} rad/s)")
        if current > 0 and target > 0 and predicted < params.min_input_speed \
                and predicted < abs(input_speed):
            return (f"{label} at output speed {output_speed:.1f} rad/s would lug the input "
                    f"down to {predicted:.0f} rad/s (limit min_input_speed "
                    f"{params.min_input_speed:g} rad/s)")
    return None


class ClutchToClutchShift:
    """One shift from `from_gear` to `to_gear`, started at time `t0` [s]; see the module doc.

    Call :meth:`update` with each measured state; it returns the pressures of every element.
    """

    def __init__(self, gearbox, from_gear, to_gear, t0, params, start_pressures=None,
                 closed_from=None):
        """`from_gear` None is a recovery: the box is in no gear of the table (a controller
        restarted in the middle of a shift); `closed_from` is then its locked set, which the
        shift leaves as the off-going elements (those not in `to_gear`) and keeps (those in it)."""
        if from_gear is None and closed_from is None:
            raise ValueError("a shift from no gear needs the locked set (closed_from)")
        closed_from = gearbox.gears[from_gear] if from_gear is not None else set(closed_from)
        closed_to = gearbox.gears[to_gear]
        self.gearbox, self.params = gearbox, params
        self.from_gear, self.to_gear, self.t0 = from_gear, to_gear, t0
        free = gearbox.free_direction
        # friction elements are commanded; one-way clutches lock and free by themselves
        self.off_going = sorted(i for i in closed_from - closed_to if not free[i])
        self.on_coming = sorted(i for i in closed_to - closed_from if not free[i])
        self.kept = sorted(i for i in closed_from & closed_to if not free[i])
        self.freewheels_on = sorted(i for i in closed_to - closed_from if free[i])
        r_from = gearbox.ratio(from_gear) if from_gear is not None else None
        r_to = gearbox.ratio(to_gear)
        self.upshift = bool(from_gear is not None and from_gear > 0 and to_gear > 0 and r_from
                            and r_to and r_to < r_from)
        n = gearbox.n_clutches
        self._start = list(start_pressures) if start_pressures is not None else \
            [params.holding_pressure if i in closed_from else 0.0 for i in range(n)]
        self._slip0 = {}          # on-coming |slip| at the start of the inertia phase [rad/s]
        self._integral = {i: 0.0 for i in self.on_coming}  # [rad]
        self._lock_time = {}      # on-coming: when first seen locked [s]
        self._lock_from = {}      # on-coming: pressure when it locked [Pa]
        self._last_t = None
        self.pressures = list(self._start)
        self.phase = "fill"
        self.end_time = None

    @property
    def label(self):
        if self.from_gear is None:
            return f"recovery into {self.gearbox.label(self.to_gear)}"
        return f"shift {shift_label(self.from_gear, self.to_gear, self.gearbox)}"

    @property
    def finished(self):
        return self.phase in ("done", "failed")

    @property
    def lock_time(self):
        """[s] when the last on-coming element (or freewheel) locked; None while one slips."""
        if any(i not in self._lock_time for i in self.on_coming + self.freewheels_on):
            return None
        return max(self._lock_time.values(), default=self.t0)

    def update(self, t, slips, locked):
        """Pressures [Pa] of every element for time `t` [s] after the measured state.

        Parameters
        ----------
        t : float
            Time of the state [s].
        slips : sequence of float
            Slip of each element [rad/s].
        locked : sequence of bool
            Lock state of each element.

        Returns
        -------
        list of float
        """
        prm = self.params
        tau = t - self.t0
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        p = [0.0] * self.gearbox.n_clutches
        for i in self.kept:
            p[i] = prm.holding_pressure
        if self.finished:
            for i in self.on_coming:
                p[i] = prm.holding_pressure
            self.pressures = p
            return p
        t_fill, t_torque = prm.fill_time, prm.fill_time + prm.torque_phase_time
        for i in self.off_going:
            if tau < t_fill:
                p[i] = _ramp(tau / t_fill if t_fill else 1.0, self._start[i],
                             min(self._start[i], prm.off_going_level))
            elif tau < t_torque:
                p[i] = _ramp((tau - t_fill) / prm.torque_phase_time,
                             min(self._start[i], prm.off_going_level), 0.0)
        for i in self.on_coming:
            if locked[i] and i not in self._lock_time and tau >= t_fill:
                self._lock_time[i] = t
                self._lock_from[i] = self.pressures[i]
            if i in self._lock_time:
                ramp = (t - self._lock_time[i]) / prm.lock_ramp_time if prm.lock_ramp_time else 1.0
                p[i] = _ramp(ramp, self._lock_from[i], prm.holding_pressure)
            elif tau < t_fill:   # a fast-fill pulse, then just above the kiss point
                p[i] = prm.fast_fill_pressure if tau < prm.fast_fill_time else prm.fill_pressure
            elif tau < t_torque:
                p[i] = _ramp((tau - t_fill) / prm.torque_phase_time, prm.fill_pressure,
                             prm.torque_phase_pressure)
            else:
                p[i] = self._slip_control(i, tau - t_torque, abs(slips[i]), dt)
        for i in self.freewheels_on:   # not commanded: watched until it locks by itself
            if locked[i] and i not in self._lock_time and tau >= t_fill:
                self._lock_time[i] = t
        watched = self.on_coming + self.freewheels_on
        if tau < t_fill:
            self.phase = "fill"
        elif tau < t_torque:
            self.phase = "torque"
        elif any(i not in self._lock_time for i in watched):
            self.phase = "inertia"
        else:
            self.phase = "lock"
        ramps_done = all(t - self._lock_time[i] >= prm.lock_ramp_time for i in self.on_coming
                         if i in self._lock_time)
        in_target = self.gearbox.gear_of(i for i, v in enumerate(locked) if v) == self.to_gear
        if tau >= t_torque and ramps_done and in_target and \
                all(i in self._lock_time for i in watched):
            self.phase, self.end_time = "done", t
            for i in self.on_coming:
                p[i] = prm.holding_pressure
        elif tau > prm.timeout:
            self.phase, self.end_time = "failed", t
            for i in self.on_coming:
                p[i] = prm.holding_pressure
        self.pressures = p
        return p

    def _slip_control(self, i, tau_inertia, slip, dt):
        """PI law on the slip of on-coming element `i` during the inertia phase [Pa]."""
        prm = self.params
        slip0 = self._slip0.setdefault(i, slip)
        frac = 1.0 - tau_inertia / prm.inertia_phase_time if prm.inertia_phase_time else 0.0
        error = slip - slip0 * max(0.0, frac)  # [rad/s], > 0: slipping too fast
        self._integral[i] += error * dt
        p = prm.torque_phase_pressure + prm.slip_gain * error + \
            prm.slip_integral_gain * self._integral[i]
        if p > prm.max_shift_pressure:   # anti-windup: hold the integral at the limit
            self._integral[i] -= error * dt
            return prm.max_shift_pressure
        if p < prm.fill_pressure:
            self._integral[i] -= error * dt
            return prm.fill_pressure
        return p


def recovery_gear(gearbox, input_speed, output_speed, params):
    """The forward gear to engage when the box is found in no gear: the one whose ratio is
    nearest the measured input/output speed ratio (the least slip to take out), among those
    that keep the input under ``max_input_speed``; the lowest forward gear when the output
    hardly turns (below ``max_reverse_speed``) or none fits.

    Parameters
    ----------
    gearbox : Gearbox
    input_speed, output_speed : float
        Measured speeds [rad/s].
    params : ShiftParams

    Returns
    -------
    int
        Gear id.
    """
    forward = sorted(g for g in gearbox.gears if 0 < g < 64 and gearbox.ratio(g))
    if abs(output_speed) < params.max_reverse_speed or not forward:
        return forward[0] if forward else min(gearbox.gears, key=abs)
    fits = [g for g in forward if abs(gearbox.ratio(g) * output_speed) <= params.max_input_speed]
    if not fits:
        return forward[-1]
    measured = input_speed / output_speed
    return min(fits, key=lambda g: abs(gearbox.ratio(g) - measured))


def _ramp(frac, start, end):
    frac = 0.0 if frac < 0.0 else 1.0 if frac > 1.0 else frac
    return start + (end - start) * frac
