"""Hydraulic actuation of the friction elements: what turns a controller's pressure setpoint
into the pressure that clamps the plates.

Per element (optional, parameters per element): the controller commands a setpoint. An empty
piston first fills: its stroke volume at a flow that rises with the setpoint (proportional,
up to a maximum), with no torque during the fill. Filled, its pressure follows the setpoint
(delayed by an optional dead time) with a first-order lag, solved exactly over each step. The
clamp pressure is max(0, p - p_spring): p_spring, the return spring's pressure, is the kiss
point. Below it the piston strokes back (over ``return_time``), and the next apply needs a new
fill. Published per element: setpoint, actual pressure, fill fraction 0..1.
"""
import math
from collections import deque
from dataclasses import dataclass

from .validate import ConfigError, mapping, non_negative, positive

FIELDS = ("fill_volume", "fill_flow_gain", "max_fill_flow", "time_constant", "dead_time",
          "spring_pressure", "return_time")


@dataclass(frozen=True)
class ActuatorData:
    """One element's hydraulics (SI units)."""

    fill_volume: float     # [m^3] piston stroke volume
    fill_flow_gain: float  # [m^3/s per Pa] fill flow per Pa of setpoint
    max_fill_flow: float   # [m^3/s]
    time_constant: float   # [s] of the pressure lag once filled
    dead_time: float       # [s] before the setpoint acts
    spring_pressure: float  # [Pa] return spring: the kiss point
    return_time: float     # [s] for the piston to stroke back empty

    def fill_flow(self, setpoint):
        """Fill flow [m^3/s] at `setpoint` [Pa] (0 at or below the kiss point)."""
        if setpoint <= self.spring_pressure:
            return 0.0
        return min(self.max_fill_flow, self.fill_flow_gain * setpoint)


def actuators_from_dict(data, element_names, field="hydraulics"):
    """Read a hydraulics section: ``{defaults: {...}, ELEMENT: {...}, ...}``; every element
    named gets an actuator (its values over the defaults); elements not named have none."""
    mapping(data, field, optional=("defaults", *element_names))
    defaults = mapping(data.get("defaults", {}), f"{field}.defaults", optional=FIELDS)
    out = {}
    for name in element_names:
        if name not in data:
            continue
        own = mapping(data[name] or {}, f"{field}.{name}", optional=FIELDS)
        values = {**defaults, **own}
        missing = [k for k in FIELDS if k not in values]
        if missing:
            raise ConfigError(f"{field}.{name}: missing {missing[0]!r} (give it here or in "
                              f"{field}.defaults)")
        f = f"{field}.{name}"
        out[name] = ActuatorData(
            fill_volume=positive(values["fill_volume"], f"{f}.fill_volume"),
            fill_flow_gain=positive(values["fill_flow_gain"], f"{f}.fill_flow_gain"),
            max_fill_flow=positive(values["max_fill_flow"], f"{f}.max_fill_flow"),
            time_constant=positive(values["time_constant"], f"{f}.time_constant"),
            dead_time=non_negative(values["dead_time"], f"{f}.dead_time"),
            spring_pressure=non_negative(values["spring_pressure"], f"{f}.spring_pressure"),
            return_time=positive(values["return_time"], f"{f}.return_time"))
    return out


class Actuator:
    """The state of one element's hydraulics: fill fraction, actual pressure, delay line."""

    def __init__(self, data, dt, filled=False, pressure=0.0):
        self.data, self.dt = data, dt
        n = int(round(data.dead_time / dt))
        self._delay = deque([pressure] * n, maxlen=n) if n else None
        self._lag = math.exp(-dt / data.time_constant)
        self.fill = 1.0 if filled else 0.0
        self.pressure = pressure if filled else 0.0   # [Pa] in the piston chamber
        self.setpoint = pressure

    @property
    def clamp_pressure(self):
        """The pressure clamping the plates [Pa]: max(0, p - p_spring) once filled, else 0."""
        return max(0.0, self.pressure - self.data.spring_pressure) if self.fill >= 1.0 else 0.0

    def advance(self, setpoint):
        """One step with `setpoint` [Pa] commanded; returns the clamp pressure [Pa] at its end."""
        d, dt = self.data, self.dt
        self.setpoint = setpoint
        if self._delay is not None:
            acting = self._delay[0]
            self._delay.append(setpoint)
        else:
            acting = setpoint
        rest = dt   # [s] of the step left after any fill
        if self.fill < 1.0:
            flow = d.fill_flow(acting)
            if flow > 0.0:
                need = (1.0 - self.fill) * d.fill_volume / flow   # [s] to fill
                if need >= dt:
                    self.fill += flow * dt / d.fill_volume
                    rest = 0.0
                else:
                    self.fill, rest = 1.0, dt - need
            else:   # not applied: the empty piston stays (or strokes further) back
                self.fill = max(0.0, self.fill - dt / d.return_time)
                rest = 0.0
            self.pressure = 0.0 if self.fill < 1.0 else self.pressure
        if self.fill >= 1.0 and rest > 0.0:   # filled: exact first-order lag over the rest
            a = self._lag if rest == dt else math.exp(-rest / d.time_constant)
            self.pressure = acting + (self.pressure - acting) * a
            if self.pressure < d.spring_pressure and acting < d.spring_pressure:
                # below the kiss point the spring pushes the piston back: a new fill next time
                self.fill = max(0.0, 1.0 - dt / d.return_time)
        return self.clamp_pressure
