"""The example controller's diagnosis (no ROS): plausibility checks on what it sees, each a fault
code with its reason and the reaction the controller takes (:class:`ShiftController
<pgbox_sim.control.shift_control.ShiftController>` acts on them), as a transmission controller's
diagnostic software does.

Codes (each reported once, when it is first set, at level ERROR):

``GEAR_RATIO``
    Outside shifts, with the output turning, the measured input/output ratio is off the gear's
    by more than ``ratio_tolerance`` for ``ratio_debounce`` seconds. Reaction: the gear is
    held if its elements still hold; otherwise the elements that slip are taken out of use and
    the box goes to a limp-home gear it can reach with the others.
``SHIFT_INCOMPLETE``
    A shift did not complete in its time. Reaction: it is tried once more; failing again, its
    on-coming elements are taken out of use and the box goes back to the old gear, or to a
    limp-home gear where the old one needs an element out of use.
``SPEED_SENSOR``
    In a gear, a speed sensor's reading is off what the gear's ratio makes of the others (the
    engine's: the turbine's when locked up): 0 (dropout), stuck while the others move
    (frozen), or off by an offset. Reaction: a substitute from the other sensors and the
    ratio; no more shifts while the output sensor has no substitute.
``TCC_SLIP``
    The lock-up clutch does not follow its command: commanded closed, it still slips after
    its apply time and ``tcc_debounce``; or commanded open, it stays locked. Reaction: it is
    opened and the controller stops locking up.
``TORQUE_REDUCTION``
    A torque reduction asked of the engine does not show in its torque
    ``reduction_check_time`` after the request. Reaction: the inertia phase of later shifts is
    ``inertia_stretch`` times longer (the shift takes the energy without the engine's help).
"""
from dataclasses import dataclass

LEVEL_ERROR = "ERROR"
#: The controller node's parameters of the diagnosis: this prefix and a DiagnosisParams field.
DIAGNOSIS_PREFIX = "diagnosis_"
CODES = ("GEAR_RATIO", "SHIFT_INCOMPLETE", "SPEED_SENSOR", "TCC_SLIP", "TORQUE_REDUCTION")


@dataclass(frozen=True)
class DiagnosisParams:
    """Thresholds of the checks (SI units); ``enabled`` 0 switches the diagnosis off (the
    controller then reacts to nothing: the bench's proof that its fault cases are real)."""

    enabled: float = 1.0
    ratio_tolerance: float = 0.05         # relative
    ratio_debounce: float = 0.15          # [s]
    ratio_min_output_speed: float = 5.0   # [rad/s] below it the ratio is not judged
    sensor_tolerance: float = 0.15        # relative, against what the others give
    sensor_quantum: float = 50.0          # [rad/s] and at least this (the wheels count in steps)
    sensor_min_speed: float = 20.0        # [rad/s] below what the others give: not judged
    tcc_slip_limit: float = 3.0           # [rad/s] slip of a lock-up clutch commanded closed
    tcc_debounce: float = 0.4             # [s] after the apply time
    reduction_check_time: float = 0.06    # [s] after a torque-reduction request
    reduction_seen_fraction: float = 0.3  # of the request that must show in the engine torque
    inertia_stretch: float = 1.6          # the inertia phase's time x this after TORQUE_REDUCTION


@dataclass(frozen=True)
class FaultCode:
    """A fault code set: when [s], which, why, and what the controller does about it."""

    t: float
    code: str
    reason: str
    reaction: str
    level: str = LEVEL_ERROR


class Diagnosis:
    """The checks' states and the codes set so far (:attr:`codes`, in order); :meth:`set`
    reports a code once (``on_code(FaultCode)``)."""

    def __init__(self, gearbox, params=None, on_code=None):
        self.gearbox = gearbox
        self.params = params or DiagnosisParams()
        self.codes = []
        self._set_codes = set()    # the codes among them (asked every tick)
        self._keys = set()         # (code, key) set
        self._on_code = on_code
        self._ratio_since = None
        self._tcc_since = None
        self._sensor_last = {}     # name -> (reading, repeats)
        self.substitutes = {}      # sensor name -> what stands in for it ("turbine / ratio")
        self.out_of_use = set()    # element indices the controller no longer uses

    @property
    def enabled(self):
        return self.params.enabled > 0.0

    def active(self, code):
        """Whether `code` has been set."""
        return code in self._set_codes

    def set(self, t, code, reason, reaction, key=None, level=LEVEL_ERROR):
        """Set `code` at `level` (once per `key`, a sensor's name: a code already set is not
        reported again); the FaultCode, or None."""
        if (code, key) in self._keys:
            return None
        self._keys.add((code, key))
        fault = FaultCode(t, code, reason, reaction, level)
        self.codes.append(fault)
        self._set_codes.add(code)
        if self._on_code is not None:
            self._on_code(fault)
        return fault

    # ---- the checks -------------------------------------------------------------------------
    def gear_ratio(self, t, gear, input_speed, output_speed):
        """The gear's ratio against the measured one, outside shifts; the ratio measured when
        it has been off for the debounce time (once per episode), else None."""
        prm = self.params
        ratio = self.gearbox.ratio(gear) if gear is not None and gear != 0 else None
        if not ratio or abs(output_speed) < prm.ratio_min_output_speed:
            self._ratio_since = None
            return None
        measured = input_speed / output_speed
        if abs(measured / ratio - 1.0) <= prm.ratio_tolerance:
            self._ratio_since = None
            return None
        if self._ratio_since is None:
            self._ratio_since = t
        if t - self._ratio_since + 1e-9 >= prm.ratio_debounce:
            self._ratio_since = None
            return measured
        return None

    def lockup(self, t, closed, since, locked, slip):
        """True when the lock-up clutch has not followed its command for the debounce time:
        commanded `closed` for `since` [s] past its apply time and slipping, or commanded open
        for `since` [s] (more than the debounce time: the piston's release) and locked."""
        prm = self.params
        if not closed:   # open for longer than its release takes, and still locked
            self._tcc_since = None
            return locked and since > prm.tcc_debounce
        wrong = since > 0.0 and not locked and abs(slip) > prm.tcc_slip_limit
        if not wrong:
            self._tcc_since = None
            return False
        if self._tcc_since is None:
            self._tcc_since = t
        return t - self._tcc_since + 1e-9 >= prm.tcc_debounce

    def sensors(self, readings, ratio, tcc_locked):
        """Implausible sensors among `readings` ({name: rad/s}), judged in a gear of `ratio`
        (None in no gear or in a shift: not judged) and whether the lock-up clutch is locked:
        ``{name: why}``. A toothed wheel's reading is quantised (a 30-tooth wheel read over
        10 ms counts in steps of 21 rad/s): a reading is off when it misses what the others
        give by more than ``sensor_tolerance`` of it and ``sensor_quantum``."""
        prm = self.params
        if not ratio or "turbine" not in readings or "output" not in readings:
            return {}
        turbine, output = readings["turbine"], readings["output"]
        q = prm.sensor_quantum
        # what the others give, and how far apart a healthy reading may be: the other's
        # counting step through the ratio (the output's times the ratio for the turbine)
        expected = {"output": (turbine / ratio, q), "turbine": (output * ratio, q * abs(ratio))}
        if tcc_locked and "engine" in readings:
            expected["engine"] = (turbine, q)
        bad = {}
        for name, value in readings.items():
            last, repeats = self._sensor_last.get(name, (None, 0))
            repeats = repeats + 1 if value == last else 0
            self._sensor_last[name] = (value, repeats)
            if name not in expected:
                continue
            want, step = expected[name]
            room = max(prm.sensor_tolerance * abs(want), step)
            if abs(want) < max(prm.sensor_min_speed, room):
                continue   # too slow to judge against the counting steps
            if value == 0.0:
                bad[name] = f"reads 0 where the others give {want:.1f} rad/s"
            elif abs(value - want) > room:
                frozen = f", frozen for {repeats} readings" if repeats >= 2 else ""
                bad[name] = f"reads {value:.1f} rad/s where the others give {want:.1f}{frozen}"
        if "turbine" in bad and "output" in bad:
            # each judged by the other: the engine decides where it can, else the one that
            # reads 0 or misses by more is the one out
            engine = readings.get("engine")
            if tcc_locked and engine is not None:
                keep = "turbine" if abs(engine - turbine) <= q else "output"
            else:
                miss = {n: abs(readings[n] - expected[n][0]) / max(abs(expected[n][0]), 1e-9)
                        for n in ("turbine", "output")}
                keep = min(miss, key=miss.get)
            bad.pop(keep)
        return bad
