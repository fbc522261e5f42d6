"""The example transmission controller, without ROS: gear requests in, clutch pressures out.

:class:`ShiftController` is what the ``shift_controller`` node runs on every state message;
:func:`run_closed_loop` runs it against the model directly (offline, faster than real time),
for tests and for tuning the :class:`~pgbox_sim.control.shift_plan.ShiftParams`.
"""
import math
from dataclasses import dataclass, replace

from ..model.vehicle import BRAKE
from .diagnosis import Diagnosis
from .shift_plan import ClutchToClutchShift, recovery_gear, refusal
from .temperature import LEVEL_WARN, PlateTemperatures, TemperatureParams

REREQUEST_S = 0.25   # [s] between the schedule's requests of a gear it was refused
LOCKUP = "TCC"       # the converter's lock-up clutch, where the box has one
# In limp home, with the gears above lost, the engine asked for less torque as the input nears
# max_input_speed: a proportional governor from LIMP_GOVERNOR_BAND below it [rad/s], at
# LIMP_GOVERNOR_GAIN [N*m per rad/s]. Estimates: 40 rad/s (about 400 rpm) leaves the driver
# the pull of the gear below the limit; at 10 N*m per rad/s the car's 400-odd N*m are gone by
# the limit itself.
LIMP_GOVERNOR_BAND = 40.0
LIMP_GOVERNOR_GAIN = 10.0
LIMP_NEUTRAL_REDUCTION = 1.0e4   # [N*m] all of it: the engine at its reduction floor


@dataclass
class ShiftEvent:
    """What happened to a request: ``accepted``, ``refused``, ``done`` or ``failed``; or
    ``fault``: a fault code the diagnosis set (:mod:`~pgbox_sim.control.diagnosis`)."""

    t: float               # [s] time of the event (state time)
    kind: str
    from_gear: object      # gear id or None
    to_gear: int
    message: str
    request_time: float = None  # [s]
    code: str = ""         # the fault code of a ``fault``
    level: str = ""        # its level: ERROR, or WARN (``CLUTCH_HOT``)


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

    def __init__(self, gearbox, params, on_event=None, schedule=None, diagnosis=None,
                 temperature=None):
        self.gearbox, self.params = gearbox, params
        self.schedule = schedule
        self.automatic = schedule is not None   # in D: the schedule picks the gears
        self.torque_reduction = 0.0   # [N*m] asked of the engine now
        self._tcc = gearbox.clutch_names.index(LOCKUP) if LOCKUP in gearbox.clutch_names else None
        self._top_gear = max(gearbox.forward_gears, default=None)   # what a schedule may ask
        self._holding = {}   # (gear, holding pressure [Pa]) -> the pressures holding the gear
        self._tcc_since = None    # [s] when the lock-up apply started
        self._scheduled = (None, -1.0)   # (gear, t) of the schedule's last request
        self.shift = None         # the shift in progress
        self.gear = None          # gear the controller holds when idle
        self.events = []          # ShiftEvent, in order, when there is no on_event
        self._on_event = on_event if on_event is not None else self.events.append
        self.counts = dict(accepted=0, refused=0, done=0, failed=0, fault=0)
        self._last = None         # (t, gear, w_in, w_out) of the newest state
        self._commanded = None    # the pressures [Pa] returned last
        # the diagnosis (DiagnosisParams; default: on) and what its codes changed
        self.diagnosis = Diagnosis(gearbox, diagnosis, on_code=self._on_code)
        self._retry_from = None   # a failed shift tried again: the gear it started from
        self._limp_pending = False   # in neutral until a healthy gear is within the limits
        self._tcc_off = False     # TCC_SLIP: no more lock-up
        self._tcc_open_since = None   # [s] since the lock-up clutch was commanded open
        # (t asked [s], engine torque then [N*m], reduction [N*m], lowest torque since [N*m])
        self._reduction = None
        self._reducing = False    # the inertia phase's reduction is held
        self._release = None      # [s] the anti-shuffle's damping acts until then
        self._output_trend, self._trend_at = 0.0, None   # its low pass of the output speed
        self._locked = self._slips = None   # the newest state's locked list and slips
        # temperature (TemperatureParams; default: no tables, no protection): the ATF read,
        # the plates estimated (control/temperature.py)
        self.temperature = temperature or TemperatureParams()
        self.plates = PlateTemperatures(gearbox, self.temperature, skip=(BRAKE,))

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
        if why is None:
            why = self._out_of_use(target)
        if why is None:
            why = self._too_hot(current, target)
        if why is not None:
            return self._event(t, "refused", current, target, why)
        self.shift = ClutchToClutchShift(self.gearbox, current, target, t, self._shift_params(),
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
        self._locked, self._slips = locked, slips
        self._follow_output(t, output_speed)
        if self.plates.temperatures and self.temperature.protects:
            self._protect(t, slips)
        if self.shift is None and self.diagnosis.enabled and self.gear not in (None, 0):
            self._check_ratio(t, input_speed, output_speed, slips, locked)
        if self.shift is None and self._limp_pending:
            self._limp_when_it_fits(t, output_speed, locked)
        if self.shift is None and gear is not None and self.automatic and \
                vehicle_speed is not None and pedal is not None and gear > 0 and \
                vehicle_speed == vehicle_speed:
            self._follow_schedule(t, gear, vehicle_speed, pedal)
        if self.shift is None and gear is None and self.gear is None:
            self._recover(t, input_speed, output_speed, locked)
        if self.shift is None:
            self._release_reduction(t)
            if gear is not None:
                self.gear = gear
            else:   # after a failed shift: its target's elements at holding pressure close
                gear = self.gear
            key = (gear, self.params.holding_pressure)
            hold = self._holding.get(key)
            if hold is None:
                closed, free = self.gearbox.gears[gear], self.gearbox.free_direction
                hold = self._holding[key] = tuple(
                    key[1] if i in closed and not free[i] else 0.0
                    for i in range(self.gearbox.n_clutches))
            self._commanded = list(hold)   # a list of its own: the lock-up's pressure goes in
            self._lockup(t, gear, vehicle_speed, self._commanded)
            return self._commanded
        p = self._commanded = self.shift.update(t, slips, locked)
        # released for the shift, or held through a power-on upshift (tcc_hold_in_upshifts)
        s = self.shift
        held = (self.params.tcc_hold_in_upshifts > 0 and s.upshift and s.from_gear is not None
                and self._tcc_since is not None
                and self.gearbox.base_gear(s.from_gear) >= self.params.tcc_min_gear)
        self._lockup(t, s.from_gear if held else None, vehicle_speed, p)
        self._reduce_torque(engine_torque)
        self._limp_governor()
        if self.shift.finished:
            s = self.shift
            # idle from here on (the event reports phase idle), then from the next state:
            # hold the gear the gearbox is in
            self.shift, self.gear = None, s.to_gear
            self._release_reduction(t)
            took = s.end_time - s.t0
            if s.phase == "done":
                locked_after = s.lock_time - s.t0
                self._event(t, "done", s.from_gear, s.to_gear,
                            f"{s.label}: locked after {locked_after:.3f} s, "
                            f"at holding pressure after {took:.3f} s", request_time=s.t0)
                self._retry_from = None
            else:
                stuck = [self.gearbox.clutch_names[i] for i in s.on_coming + s.freewheels_on
                         if not locked[i]]
                self._event(t, "failed", s.from_gear, s.to_gear,
                            f"{s.label} not done after {took:.3f} s (not locked: "
                            f"{', '.join(stuck) or 'none'}); on-coming put at holding pressure",
                            request_time=s.t0)
                if self.diagnosis.enabled:
                    self._after_failed_shift(t, s, locked, input_speed, output_speed)
        return p

    # ---- the diagnosis's reactions ------------------------------------------------------------
    def on_sensors(self, t, readings):
        """The speed sensors' readings ({``engine``, ``turbine``, ``output``: rad/s}) taken at
        `t` [s]: judged for plausibility (SPEED_SENSOR). The controller itself steers by the
        state's speeds; a sensor found implausible gets a substitute from the others and the
        ratio, and without one for the output no more shifts are asked."""
        diag = self.diagnosis
        if not diag.enabled or self._locked is None:
            return
        gb = self.gearbox
        in_gear = self.shift is None and self.gear not in (None, 0) and all(
            self._locked[i] for i in gb.gears[self.gear] if not gb.free_direction[i])
        ratio = gb.ratio(self.gear) if in_gear else None
        tcc = self._tcc is not None and self._locked[self._tcc]
        bad = {n: why for n, why in diag.sensors(readings, ratio, tcc).items()
               if n not in diag.substitutes}
        for name, why in sorted(bad.items()):
            stand_in = {"output": "turbine / gear ratio", "turbine": "output x gear ratio",
                        "engine": "turbine (locked up) or the converter's"}[name]
            if name == "output" and "turbine" in diag.substitutes:
                stand_in = None
            diag.substitutes[name] = stand_in
            reaction = (f"substitute: {stand_in}" if stand_in else
                        "no substitute: no more shifts")
            diag.set(t, "SPEED_SENSOR", f"{name} speed sensor {why}", reaction, key=name)
            if stand_in is None:
                self.automatic = False

    def _on_code(self, fault):
        gear = self.gear if self.gear is not None else 0
        self._event(fault.t, "fault", gear, gear, f"{fault.code}: {fault.reason}; "
                    f"{fault.reaction}", code=fault.code, level=fault.level)

    # ---- temperature ------------------------------------------------------------------------
    def on_atf_temperature(self, t, value):
        """The ATF temperature sensor's reading [degC] at `t` [s]: the fills follow it, the
        plates' estimate cools to it."""
        if value == value:
            self.plates.read_atf(value)

    def _protect(self, t, slips):
        commanded = self._commanded
        filling = self.shift.on_coming if self.shift is not None and \
            self.shift.phase == "fill" else ()
        unused = self.diagnosis.out_of_use
        if commanded is not None and (filling or unused):
            # a filling piston carries no torque, whatever its fast-fill pulse asks; an element
            # the diagnosis found not holding carries what it cannot tell
            commanded = list(commanded)
            for i in (*filling, *unused):
                commanded[i] = 0.0
        warned, limited = self.plates.update(t, slips, commanded)
        if not (warned or limited):   # (nothing crossed a threshold: every state but a few)
            return
        prm, names = self.temperature, self.gearbox.clutch_names
        for i in sorted(warned):
            self.diagnosis.set(t, "CLUTCH_HOT", f"{names[i]} plates at "
                               f"{self.plates.temperatures[i]:.0f} degC (estimated), above "
                               f"{prm.warn_temperature:g}", "warned", key=i, level=LEVEL_WARN)
        for i in sorted(limited):
            self.diagnosis.set(t, "CLUTCH_PROTECTION", f"{names[i]} plates at "
                               f"{self.plates.temperatures[i]:.0f} degC (estimated), above "
                               f"{prm.limit_temperature:g}",
                               f"no shift onto {names[i]} until below "
                               f"{prm.limit_temperature - prm.protection_hysteresis:g} degC",
                               key=i)

    def _too_hot(self, current, target):
        """Why a shift onto elements the protection holds off is refused, or None."""
        hot = self.plates.hot
        if not hot or current is None or target not in self.gearbox.gears:
            return None
        closed = self.gearbox.gears.get(current, ())
        onto = [i for i in self.gearbox.gears[target] if i not in closed and i in hot]
        if not onto:
            return None
        names = self.gearbox.clutch_names
        return ("clutch protection: " + ", ".join(
            f"{names[i]} at {self.plates.temperatures[i]:.0f} degC (estimated)" for i in onto)
            + f", above {self.temperature.limit_temperature:g}")

    def _shift_params(self):
        """The shift parameters now: the inertia phase stretched after TORQUE_REDUCTION, the
        fills as the ATF temperature read asks (TemperatureParams)."""
        prm = self.params
        if self.diagnosis.active("TORQUE_REDUCTION"):
            stretch = self.diagnosis.params.inertia_stretch
            prm = replace(prm, inertia_phase_time=prm.inertia_phase_time * stretch)
        time_factor, pressure_factor = self.temperature.fill_factors(self.plates.atf_temperature)
        if time_factor != 1.0 or pressure_factor != 1.0:
            prm = replace(prm, fill_time=prm.fill_time * time_factor,
                          fast_fill_time=prm.fast_fill_time * time_factor,
                          fast_fill_pressure=prm.fast_fill_pressure * pressure_factor)
        return prm

    def _out_of_use(self, target):
        """Why gear `target` is out of reach with the elements out of use, or None."""
        lost = self.diagnosis.out_of_use & set(self.gearbox.gears.get(target, ()))
        if not lost:
            return None
        names = ", ".join(self.gearbox.clutch_names[i] for i in sorted(lost))
        return f"gear {self.gearbox.label(target)} needs {names}, out of use (diagnosis)"

    def _limp_gear(self, output_speed, prefer=None):
        """A forward gear the healthy elements reach at `output_speed` [rad/s]: `prefer` where
        it can, else the one whose input speed stays within the shift limits nearest the
        present gear's; where none stays within them, the one whose input speed is nearest
        them (never the lowest gear at speed: the wheels would drive the engine far past its
        rev limit; found by pgbox-sim falsify, D lost in 7th at 32 m/s)."""
        gb, prm = self.gearbox, self.params
        lost = self.diagnosis.out_of_use
        fits = []
        for g in gb.forward_gears:
            if lost & set(gb.gears[g]):
                continue
            w_in = abs(output_speed) * gb.ratio(g)
            if w_in <= prm.max_input_speed and (not prm.min_input_speed or
                                                w_in >= prm.min_input_speed or g == 1):
                fits.append(g)
        if prefer in fits:
            return prefer
        if not fits:
            healthy = [g for g in gb.forward_gears if not lost & set(gb.gears[g])]

            def outside(g):   # [rad/s] the input speed's distance to the shift limits
                w_in = abs(output_speed) * gb.ratio(g)
                return max(0.0, w_in - prm.max_input_speed,
                           (prm.min_input_speed or 0.0) - w_in)
            best = min(healthy, key=lambda g: (outside(g), g)) if healthy else None
            neutral = 0 in gb.gears and not lost & set(gb.gears[0])
            if best is not None and neutral and \
                    abs(output_speed) * gb.ratio(best) > prm.max_input_speed:
                self._limp_pending = True   # every gear left would overspeed the input:
                return 0                    # neutral until the car has slowed for one
            return best
        here = gb.base_gear(self.gear) if self.gear not in (None, 0) and self.gear > 0 else 1
        return min(fits, key=lambda g: (abs(gb.base_gear(g) - here), -g))

    def _limp_when_it_fits(self, t, output_speed, locked):
        """In neutral after a diagnosis left no healthy gear within the input speed limit:
        the limp-home gear engaged once one is (the car has slowed)."""
        self._limp_pending = False
        target = self._limp_gear(output_speed)   # neutral again while none fits
        if target:
            self.gear = target
            self._engage(t, target, locked)

    def _engage(self, t, target, locked):
        """A shift from the locked set into `target` (a reaction: reported accepted)."""
        closed = [i for i, v in enumerate(locked) if v]
        self.shift = ClutchToClutchShift(self.gearbox, None, target, t, self._shift_params(),
                                         start_pressures=self._commanded, closed_from=closed)
        self._event(t, "accepted", None, target, self.shift.label, request_time=t)

    def _check_ratio(self, t, input_speed, output_speed, slips, locked):
        measured = self.diagnosis.gear_ratio(t, self.gear, input_speed, output_speed)
        if measured is None or self.diagnosis.active("GEAR_RATIO"):
            return
        gb = self.gearbox
        ratio = gb.ratio(self.gear)
        slipping = sorted(i for i in gb.gears[self.gear]
                          if not gb.free_direction[i] and not locked[i])
        names = ", ".join(gb.clutch_names[i] for i in slipping)
        if not slipping:
            self.diagnosis.set(t, "GEAR_RATIO", f"ratio {measured:.3f} in gear "
                               f"{gb.label(self.gear)} ({ratio:.3f}) with its elements locked",
                               f"gear {gb.label(self.gear)} held")
            return
        self.diagnosis.out_of_use.update(slipping)
        limp = self._limp_gear(output_speed)
        self.diagnosis.set(t, "GEAR_RATIO", f"ratio {measured:.3f} in gear "
                           f"{gb.label(self.gear)} ({ratio:.3f}): {names} slip",
                           f"{names} out of use; " + self._limp_text(limp))
        if limp is not None:
            self.gear = limp
            self._engage(t, limp, locked)

    def _limp_text(self, target):
        if target is None:
            return "limp home in gear none"
        if target == 0 and self._limp_pending:
            return (f"limp home: neutral until a healthy gear keeps the input under "
                    f"{self.params.max_input_speed:g} rad/s")
        return f"limp home in gear {self.gearbox.label(target)}"

    def _after_failed_shift(self, t, s, locked, input_speed, output_speed):
        """A failed shift tried once more; failing again, back to the old gear or limp home."""
        gb = self.gearbox
        if self._retry_from is None:   # the first failure: once more, from where it stands
            self._retry_from = s.from_gear if s.from_gear is not None else 0
            self.gear = s.to_gear
            self._engage(t, s.to_gear, locked)
            return
        first, self._retry_from = self._retry_from, None
        stuck = sorted(i for i in s.on_coming if not locked[i])
        self.diagnosis.out_of_use.update(stuck)
        back = first if first > 0 else None
        target = self._limp_gear(output_speed, prefer=back)
        names = ", ".join(gb.clutch_names[i] for i in stuck) or "none"
        label = gb.label(first) + "->" + gb.label(s.to_gear) if first else s.label
        if target is None:
            reaction = "no gear left to reach: the box stays as it is"
        elif target == back:
            reaction = f"back to gear {gb.label(target)}"
        else:
            reaction = self._limp_text(target)
        self.diagnosis.set(t, "SHIFT_INCOMPLETE", f"{label} failed twice (not locked: {names})",
                           f"{names} out of use; {reaction}", key=label)
        if target is not None:
            self.gear = target
            self._engage(t, target, locked)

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
        want = min(want, self._top_gear)
        if want == base or self._out_of_use(want) is not None or \
                self._too_hot(base, want) is not None:
            return   # (in limp home the schedule does not shift into an element out of use,
            # nor onto plates the protection holds off)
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
                v > (prm.tcc_off_speed if engaged else prm.tcc_on_speed)) and not self._tcc_off
        if not want:
            self._tcc_since = None
            if self._tcc_open_since is None:
                self._tcc_open_since = t
            p[self._tcc] = 0.0
            self._check_lockup(t, False, t - self._tcc_open_since)
            return
        self._tcc_open_since = None
        if self._tcc_since is None:
            self._tcc_since = t
        frac = 1.0 if prm.tcc_apply_time <= 0 else min(1.0, (t - self._tcc_since) /
                                                       prm.tcc_apply_time)
        p[self._tcc] = prm.fill_pressure + frac * (prm.tcc_pressure - prm.fill_pressure)
        self._check_lockup(t, True, t - self._tcc_since - prm.tcc_apply_time)

    def _check_lockup(self, t, closed, since):
        """TCC_SLIP: the lock-up clutch not following its command (commanded closed for
        `since` [s] past its apply time, or open for `since` [s])."""
        diag = self.diagnosis
        if not diag.enabled or self._locked is None or diag.active("TCC_SLIP"):
            return
        locked, slip = self._locked[self._tcc], self._slips[self._tcc]
        if diag.lockup(t, closed, since, locked, slip):
            self._tcc_off = True
            diag.set(t, "TCC_SLIP", f"lock-up clutch commanded {'closed' if closed else 'open'} "
                     f"but {'slipping at ' + format(abs(slip), '.1f') + ' rad/s' if closed else 'locked'}",
                     "lock-up opened and no more locked up")

    def _reduce_torque(self, engine_torque):
        """Torque reduction [N*m] in the inertia phase of a power-on upshift."""
        s, prm = self.shift, self.params
        if prm.torque_reduction_fraction > 0 and s.upshift and s.phase == "inertia" and \
                engine_torque is not None and engine_torque > 0:
            if not self._reducing:   # from the torque at the phase's start, held
                self._reducing = True
                self.torque_reduction = prm.torque_reduction_fraction * engine_torque
                self._reduction = (self._last[0], engine_torque, self.torque_reduction,
                                   engine_torque)
                if prm.anti_shuffle_gain > 0.0:   # damping from the lock on
                    self._release = math.inf
            self._check_reduction(engine_torque)
        else:
            if self._release == math.inf:   # the inertia phase has just ended: the lock
                self._release = self._last[0] + prm.anti_shuffle_time
            self._release_reduction(self._last[0])
            self._reduction, self._reducing = None, False

    def _release_reduction(self, t):
        """No reduction for the shift: none, or the anti-shuffle's damping where it acts
        (``anti_shuffle_gain`` > 0, within ``anti_shuffle_time`` of a power-on upshift's
        lock): the output speed's swing above its trend x the gain, one-sided (the engine can
        only be asked for less)."""
        if self._release is not None and t <= self._release and self._direct():
            swing = self._last[3] - self._output_trend
            self.torque_reduction = max(0.0, self.params.anti_shuffle_gain * swing)
        else:
            self.torque_reduction, self._release = 0.0, None
        self._limp_governor()

    def _limp_governor(self):
        """In limp home (an element out of use), in a gear or shifting into one: less engine
        torque asked as the input nears ``max_input_speed`` (LIMP_GOVERNOR_*), on top of any
        reduction asked already."""
        if not self.diagnosis.out_of_use:
            return
        to_neutral = self._limp_pending or (self.shift is not None and self.shift.to_gear == 0
                                            and self.shift.from_gear is None)
        if to_neutral:   # nothing to drive: the engine held at its floor, not flaring to the
            self.torque_reduction = LIMP_NEUTRAL_REDUCTION   # limiter in neutral
            return
        over = self._last[2] - (self.params.max_input_speed - LIMP_GOVERNOR_BAND)
        if over > 0.0:
            self.torque_reduction = max(self.torque_reduction, LIMP_GOVERNOR_GAIN * over)

    def _direct(self):
        """Whether the engine's torque reaches the box directly: no converter, or its
        lock-up clutch locked (through an open converter a torque request arrives a quarter
        period late and does not damp)."""
        return self._tcc is None or bool(self._locked and self._locked[self._tcc])

    def _follow_output(self, t, output_speed):
        """The output speed's trend (the anti-shuffle's low pass), exact for a held input."""
        prm = self.params
        if prm.anti_shuffle_gain <= 0.0:
            return
        last = self._trend_at
        if last is None:
            self._output_trend = output_speed
        elif t > last:
            a = math.exp(-(t - last) / max(prm.anti_shuffle_filter, 1e-6))
            self._output_trend = output_speed + a * (self._output_trend - output_speed)
        self._trend_at = t

    def _check_reduction(self, engine_torque):
        """TORQUE_REDUCTION: the reduction asked not seen in the engine's torque."""
        diag = self.diagnosis
        if not diag.enabled or self._reduction is None or diag.active("TORQUE_REDUCTION"):
            return
        t0, before, asked, lowest = self._reduction
        lowest = min(lowest, engine_torque)   # the engine's curve moves with its speed too
        self._reduction = (t0, before, asked, lowest)
        t = self._last[0]
        if t - t0 + 1e-9 < diag.params.reduction_check_time:
            return
        self._reduction = None   # judged once per request
        if before - lowest < diag.params.reduction_seen_fraction * asked:
            diag.set(t, "TORQUE_REDUCTION", f"{asked:.0f} N*m asked of the engine at "
                     f"t = {t0:.3f} s, at most {before - lowest:.0f} N*m seen in "
                     f"{t - t0:.3f} s", f"inertia phase x {diag.params.inertia_stretch:g} "
                     f"from the next shift")

    @property
    def phase(self):
        """``idle`` or the phase of the shift in progress."""
        if self.shift is None:
            return "idle"
        return self.shift.phase

    def _event(self, t, kind, from_gear, to_gear, message, request_time=None, code="",
               level=""):
        ev = ShiftEvent(t, kind, from_gear, to_gear, message, request_time, code, level)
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
