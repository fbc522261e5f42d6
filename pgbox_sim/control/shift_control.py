"""The example transmission controller, without ROS: gear requests in, clutch pressures out.

:class:`ShiftController` is what the ``shift_controller`` node runs on every state message;
:func:`run_closed_loop` runs it against the model directly (offline, faster than real time),
for tests and for tuning the :class:`~pgbox_sim.control.shift_plan.ShiftParams`.
"""
from dataclasses import dataclass

from .shift_plan import ClutchToClutchShift, recovery_gear, refusal

REREQUEST_S = 0.25   # [s] between the schedule's requests of a gear it was refused
LOCKUP = "TCC"       # the converter's lock-up clutch, where the box has one


@dataclass
class ShiftEvent:
    """What happened to a request: ``accepted``, ``refused``, ``done`` or ``failed``."""

    t: float               # [s] time of the event (state time)
    kind: str
    from_gear: object      # gear id or None
    to_gear: int
    message: str
    request_time: float = None  # [s]


class ShiftController:
    """Clutch-to-clutch shift controller for any gearbox of the config format.

    Parameters
    ----------
    gearbox : Gearbox
    params : ShiftParams
    on_event : callable, optional
        Called with each :class:`ShiftEvent` as it happens; by default they are kept in
        :attr:`events` (a long-running user passes a callback instead).
    schedule : ShiftSchedule, optional
        With a schedule the controller drives automatically (``D``): it asks for the gears its
        lines give from vehicle speed and pedal; a request for a forward gear goes back to
        ``D``, one for N or R leaves it.

    Beyond the shifts, for a plant that has them: it fills on-coming elements with a fast-fill
    pulse, asks the engine for a torque reduction in the inertia phase of power-on upshifts
    (:attr:`torque_reduction`), and locks the converter's lock-up clutch ``TCC`` above a speed
    in the higher gears, releasing it for shifts and at low speed (the launch is on the
    converter).
    """

    def __init__(self, gearbox, params, on_event=None, schedule=None):
        self.gearbox, self.params = gearbox, params
        self.schedule = schedule
        self.automatic = schedule is not None   # in D: the schedule picks the gears
        self.torque_reduction = 0.0   # [N*m] asked of the engine now
        self._tcc = gearbox.clutch_names.index(LOCKUP) if LOCKUP in gearbox.clutch_names else None
        self._tcc_since = None    # [s] when the lock-up apply started
        self._scheduled = (None, -1.0)   # (gear, t) of the schedule's last request
        self.shift = None         # the shift in progress
        self.gear = None          # gear the controller holds when idle
        self.events = []          # ShiftEvent, in order, when there is no on_event
        self._on_event = on_event if on_event is not None else self.events.append
        self.counts = dict(accepted=0, refused=0, done=0, failed=0)
        self._last = None         # (t, gear, w_in, w_out) of the newest state
        self._commanded = None    # the pressures [Pa] returned last

    def request(self, target, from_schedule=False):
        """Ask for gear `target`; returns the :class:`ShiftEvent` (accepted or refused).

        The shift starts at the newest state seen; with no state yet the request is refused.
        With a schedule, a request for a forward gear means ``D`` (the schedule decides: the
        request is served as the schedule's choice), one for N or R takes the box out of it.
        """
        if self.schedule is not None and not from_schedule:
            self.automatic = target > 0
        if self._last is None:
            return self._event(0.0, "refused", None, target, "no gearbox state received yet")
        t, gear, w_in, w_out = self._last
        busy = self.shift.label if self.shift is not None else None
        current = gear if gear is not None else (self.gear if busy else None)
        why = refusal(self.gearbox, current, target, w_in, w_out, self.params, busy)
        if why is not None:
            return self._event(t, "refused", current, target, why)
        self.shift = ClutchToClutchShift(self.gearbox, current, target, t, self.params,
                                         start_pressures=self._commanded)
        return self._event(t, "accepted", current, target, self.shift.label, request_time=t)

    def on_state(self, t, gear, input_speed, output_speed, slips, locked, vehicle_speed=None,
                 pedal=None, engine_torque=None):
        """Pressures [Pa] to command after the state at `t` [s].

        Idle in a gear, it holds that gear (after a failed shift: its target, which holding
        pressure closes); idle in no gear of the table with no gear of its own (started in the
        middle of another controller's shift) it starts a recovery into the gear nearest the
        speeds (:func:`~pgbox_sim.control.shift_plan.recovery_gear`).

        `vehicle_speed` [m/s], `pedal` 0..1 and `engine_torque` [N*m], where the plant has
        them, drive the schedule, the lock-up and the torque reduction.
        """
        self._last = (t, gear, input_speed, output_speed)
        if self.shift is None and gear is not None and self.automatic and \
                vehicle_speed is not None and pedal is not None and gear > 0 and \
                vehicle_speed == vehicle_speed:
            self._follow_schedule(t, gear, vehicle_speed, pedal)
        if self.shift is None and gear is None and self.gear is None:
            self._recover(t, input_speed, output_speed, locked)
        if self.shift is None:
            self.torque_reduction = 0.0
            if gear is not None:
                self.gear = gear
            else:   # after a failed shift: its target's elements at holding pressure close
                gear = self.gear
            closed, free = self.gearbox.gears[gear], self.gearbox.free_direction
            self._commanded = [self.params.holding_pressure if i in closed and not free[i]
                               else 0.0 for i in range(self.gearbox.n_clutches)]
            self._lockup(t, gear, vehicle_speed, self._commanded)
            return self._commanded
        p = self._commanded = self.shift.update(t, slips, locked)
        self._lockup(t, None, vehicle_speed, p)   # released for the shift
        self._reduce_torque(engine_torque)
        if self.shift.finished:
            s = self.shift
            # idle from here on (the event reports phase idle), then from the next state:
            # hold the gear the gearbox is in
            self.shift, self.gear = None, s.to_gear
            self.torque_reduction = 0.0
            took = s.end_time - s.t0
            if s.phase == "done":
                locked_after = s.lock_time - s.t0
                self._event(t, "done", s.from_gear, s.to_gear,
                            f"{s.label}: locked after {locked_after:.3f} s, "
                            f"at holding pressure after {took:.3f} s", request_time=s.t0)
            else:
                stuck = [self.gearbox.clutch_names[i] for i in s.on_coming + s.freewheels_on
                         if not locked[i]]
                self._event(t, "failed", s.from_gear, s.to_gear,
                            f"{s.label} not done after {took:.3f} s (not locked: "
                            f"{', '.join(stuck) or 'none'}); on-coming put at holding pressure",
                            request_time=s.t0)
        return p

    def _recover(self, t, input_speed, output_speed, locked):
        """Idle with no gear of its own, and the box is in no gear (this controller started in
        the middle of another's shift): engage the gear nearest the speeds, as a shift from
        the locked set (reported accepted, from no gear)."""
        target = recovery_gear(self.gearbox, input_speed, output_speed, self.params)
        closed = [i for i, v in enumerate(locked) if v]
        self.shift = ClutchToClutchShift(self.gearbox, None, target, t, self.params,
                                         start_pressures=self._commanded, closed_from=closed)
        self._event(t, "accepted", None, target, self.shift.label, request_time=t)

    def _follow_schedule(self, t, gear, vehicle_speed, pedal):
        """Ask for the schedule's gear when it differs (a refused one again every 0.25 s)."""
        base = self.gearbox.base_gear(gear)
        want = self.schedule.target(base, vehicle_speed, pedal, int(self.params.max_skip))
        want = min(want, max(self.gearbox.forward_gears))
        if want == base:
            return
        last_gear, last_t = self._scheduled
        if want == last_gear and t - last_t < REREQUEST_S:
            return
        self._scheduled = (want, t)
        self.request(want, from_schedule=True)

    def _lockup(self, t, gear, vehicle_speed, p):
        """The lock-up clutch's pressure into `p`: applied (a ramp from fill_pressure to
        tcc_pressure) in gears from tcc_min_gear on above tcc_on_speed, held down to
        tcc_off_speed; released in a shift (`gear` None) and below."""
        if self._tcc is None:
            return
        prm = self.params
        v = vehicle_speed if vehicle_speed is not None and vehicle_speed == vehicle_speed else 0.0
        engaged = self._tcc_since is not None
        want = (prm.tcc_min_gear > 0 and gear is not None and gear > 0 and
                self.gearbox.base_gear(gear) >= prm.tcc_min_gear and
                v > (prm.tcc_off_speed if engaged else prm.tcc_on_speed))
        if not want:
            self._tcc_since = None
            p[self._tcc] = 0.0
            return
        if self._tcc_since is None:
            self._tcc_since = t
        frac = 1.0 if prm.tcc_apply_time <= 0 else min(1.0, (t - self._tcc_since) /
                                                       prm.tcc_apply_time)
        p[self._tcc] = prm.fill_pressure + frac * (prm.tcc_pressure - prm.fill_pressure)

    def _reduce_torque(self, engine_torque):
        """Torque reduction [N*m] in the inertia phase of a power-on upshift."""
        s, prm = self.shift, self.params
        if prm.torque_reduction_fraction > 0 and s.upshift and s.phase == "inertia" and \
                engine_torque is not None and engine_torque > 0:
            if self.torque_reduction == 0.0:   # from the torque at the phase's start, held
                self.torque_reduction = prm.torque_reduction_fraction * engine_torque
        else:
            self.torque_reduction = 0.0

    @property
    def phase(self):
        """``idle`` or the phase of the shift in progress."""
        if self.shift is None:
            return "idle"
        return self.shift.phase

    def _event(self, t, kind, from_gear, to_gear, message, request_time=None):
        ev = ShiftEvent(t, kind, from_gear, to_gear, message, request_time)
        self.counts[kind] += 1
        self._on_event(ev)
        return ev


def answer_state(controller, pending, t, gear, input_speed, output_speed, slips, locked,
                 **plant):
    """One controller cycle on the state at `t` [s]: make the requests that are due, then
    compute the pressures. What :func:`run_closed_loop` does per cycle, for drivers that feed
    the controller from elsewhere (a node in lockstep).

    Parameters
    ----------
    controller : ShiftController
    pending : list
        Requests not yet made, sorted by time: ``(t [s], gear)`` or ``(t, gear, load [N*m])``;
        the due ones are removed.
    t, gear, input_speed, output_speed, slips, locked
        The state (see :meth:`ShiftController.on_state`).
    **plant
        ``vehicle_speed``, ``pedal``, ``engine_torque`` where the plant has them.

    Returns
    -------
    pressures : list of float or None
        To command [Pa], every element (None: nothing to command yet).
    load : float or None
        The load torque [N*m] a due request sets, else None.
    """
    p = controller.on_state(t, gear, input_speed, output_speed, slips, locked, **plant)
    load = None
    if pending and pending[0][0] <= t + 1e-12:
        while pending and pending[0][0] <= t + 1e-12:
            req = pending.pop(0)
            if len(req) > 2:
                load = req[2]
            controller.request(req[1])
        p = controller.on_state(t, gear, input_speed, output_speed, slips, locked, **plant)
    return p, load


def run_closed_loop(sim, controller, requests, duration, load_torque=None, every=1,
                    driver=None):
    """Run `controller` against simulator `sim` (already reset).

    Parameters
    ----------
    sim : GearboxSimulator
    controller : ShiftController
    requests : list of (float, int) or (float, int, float)
        ``(time [s], gear)``, or ``(time, gear, load_torque [N*m])`` to also change the load
        from then on. A request is made at the first controller cycle at or after its time.
    duration : float
        [s] simulated time.
    load_torque : float, optional
        [N*m] load until a request changes it (default: the simulator's).
    every : int
        Model steps per controller cycle (1: the controller answers every state; 5 at 1 ms: a
        200 Hz control task); its pressures are held in between.
    driver : callable, optional
        For a :class:`~pgbox_sim.model.powertrain_sim.PowertrainSimulator`:
        ``driver(t) -> {pedal, brake, grade}`` (any of them), applied each step; the
        controller then also sees vehicle speed, pedal and engine torque, and its torque
        reduction goes to the engine.

    Returns
    -------
    list of list
        One row per step: ``[t, gear, *speeds, *slips, *torques, *locked, *pressures]``.
    """
    pending = sorted(requests, key=lambda r: r[0])
    load = sim.load_torque if load_torque is None else load_torque
    rows = []
    gb = sim.gearbox
    i_in, i_out = gb.input_index, gb.output_index
    pressures = sim.pressures
    n = int(round(duration / sim.dt))
    plant = hasattr(sim, "powertrain") and sim.powertrain.has_parts
    for k in range(n):
        if driver is not None:
            sim.set_inputs(**driver(sim.t))
        if k % every == 0:
            w = sim.speeds
            extra = {}
            if plant:
                extra = dict(vehicle_speed=sim.vehicle_speed, pedal=sim.pedal,
                             engine_torque=sim.input_torque)
            p, new_load = answer_state(controller, pending, sim.t, sim.gear, w[i_in], w[i_out],
                                       sim.slips, sim.locked, **extra)
            if plant:
                sim.set_inputs(torque_reduction=controller.torque_reduction)
            if new_load is not None:
                load = new_load
            if p is not None:
                pressures = p
        sim.step(pressures, None, load)
        rows.append([sim.t, sim.gear] + sim.speeds + sim.slips + sim.torques +
                    [float(v) for v in sim.locked] + list(sim.pressures))
    return rows
