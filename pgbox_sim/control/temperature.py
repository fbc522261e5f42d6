"""What the example controller does with temperature: its fills adapted to the ATF temperature
it reads, and protection of the plates from the temperature it estimates.

A controller cannot measure plate temperatures; it models them. Per friction element (not the
service brake, not one-way clutches) the estimate is a lumped plate heated by the friction loss
the controller infers, T = mu_d(slip) c_F p_clamp |slip| with its own command p less the kiss
point where the element slips, and cooled to the ATF temperature it reads:

    C dT/dt = T_friction |slip| - G (T - T_atf)

(`plate_heat_capacity` C [J/K], `plate_conductance` G [W/K], the calibration's; exact over each
tick). Above `warn_temperature` an element's estimate sets the code ``CLUTCH_HOT`` (level
WARN); above `limit_temperature` ``CLUTCH_PROTECTION`` (ERROR), and every shift whose on-coming
elements include that element is refused until its estimate is back below
`limit_temperature - protection_hysteresis`.

The fills: ``fill_time`` and ``fast_fill_time`` x ``fill_time_factor(T_atf)`` and
``fast_fill_pressure`` x ``fill_pressure_factor(T_atf)``, each a table over the ATF temperature
read (linear between the points, held outside), so that a cold box still fills before the
torque phase.
"""
import math
import os
from collections.abc import MutableMapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..model.tables import Table
from ..model.validate import ConfigError

try:   # the estimate's loop compiled (kernel/plates.c); PGBOX_STEP_KERNEL=python: Python only
    if os.environ.get("PGBOX_STEP_KERNEL", "").lower() == "python":
        raise ImportError("PGBOX_STEP_KERNEL=python")
    from . import _control_kernel
except ImportError:
    _control_kernel = None

LEVEL_WARN = "WARN"
#: A threshold at or above this [degC] is none: without one the plates are not estimated.
NO_PROTECTION = 1.0e4


@dataclass(frozen=True)
class TemperatureParams:
    """The calibration's temperature tables and protection thresholds (SI units, degC)."""

    fill_temperatures: tuple = ()       # [degC] points of the fill tables (increasing)
    fill_time_factors: tuple = ()       # x fill_time and fast_fill_time at those points
    fill_pressure_factors: tuple = ()   # x fast_fill_pressure at those points
    warn_temperature: float = NO_PROTECTION   # [degC] estimated plate temperature: CLUTCH_HOT
    limit_temperature: float = NO_PROTECTION  # [degC] CLUTCH_PROTECTION: its shifts refused
    #                                     (the defaults: never, no protection)
    protection_hysteresis: float = 20.0  # [K] below the limit before its shifts come back
    plate_heat_capacity: float = 600.0  # [J/K] of the estimate
    plate_conductance: float = 60.0     # [W/K] of the estimate, to the ATF
    kiss_pressure: float = 0.08e6       # [Pa] subtracted from the command: the clamp pressure

    def __post_init__(self):
        points = tuple(float(v) for v in self.fill_temperatures)
        for name in ("fill_time_factors", "fill_pressure_factors"):
            values = getattr(self, name)
            if values and len(values) != len(points):
                raise ConfigError(f"temperature parameter {name}: {len(values)} values for "
                                  f"{len(points)} fill_temperatures")
            if any(not (v > 0.0 and math.isfinite(v)) for v in values):
                raise ConfigError(f"temperature parameter {name}: expected factors > 0, got "
                                  f"{list(values)!r}")
        if any(b <= a for a, b in zip(points, points[1:])):
            raise ConfigError(f"temperature parameter fill_temperatures: must increase, got "
                              f"{list(points)!r}")
        for name in ("protection_hysteresis", "plate_heat_capacity", "plate_conductance",
                     "kiss_pressure"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                raise ConfigError(f"temperature parameter {name}: expected a finite number >= 0, "
                                  f"got {value!r}")
        if not self.plate_heat_capacity > 0.0:
            raise ConfigError("temperature parameter plate_heat_capacity: must be > 0")
        if self.limit_temperature < self.warn_temperature:
            raise ConfigError(f"temperature parameter limit_temperature "
                              f"{self.limit_temperature:g} is below warn_temperature "
                              f"{self.warn_temperature:g}")

    @cached_property   # (frozen: asked every state)
    def protects(self):
        """Whether a threshold is set (below :data:`NO_PROTECTION`)."""
        return min(self.warn_temperature, self.limit_temperature) < NO_PROTECTION

    def fill_factors(self, atf_temperature):
        """(x fill times, x fast-fill pressure) at `atf_temperature` [degC]; (1, 1) without
        tables or without a reading (NaN)."""
        if atf_temperature != atf_temperature:
            return 1.0, 1.0
        return tuple(Table(self.fill_temperatures, ys)(atf_temperature) if ys else 1.0
                     for ys in (self.fill_time_factors, self.fill_pressure_factors))


class PlateTemperatures:
    """The controller's estimate of each element's plate temperature [degC]; see the module
    docstring. :meth:`update` once per state; :attr:`hot` the elements above the limit."""

    def __init__(self, gearbox, params, skip=()):
        self.gearbox, self.params = gearbox, params
        fr = gearbox.friction
        self._mu = (fr.a, fr.b, fr.decay)
        self.index = [i for i in range(gearbox.n_clutches)
                      if not gearbox.free_direction[i] and gearbox.clutch_names[i] not in skip]
        self.temperatures = {}      # element index -> [degC], from the first ATF reading on
        self._temps = None          # the same as a float64 array, in `index` order
        self.atf_temperature = math.nan
        self.hot = set()            # elements above the limit: their shifts are refused
        self.warned = set()
        self._t = None
        self._c_f = [float(c) for c in gearbox.c_F]   # [N*m/Pa] per element
        self._decay_dt, self._decay_factor = None, 1.0   # the plates' decay over a tick
        self._compiled = _control_kernel is not None and bool(self.index)
        if self._compiled:
            self._index = tuple(self.index)
            self._c_f_modelled = np.array([self._c_f[i] for i in self.index])
            self._coef = np.zeros(9)
            self._coef_key = None   # (ATF temperature, tick) the coefficients were set for

    def read_atf(self, value):
        """The ATF temperature read [degC]; the plates start there."""
        self.atf_temperature = float(value)
        if not self.temperatures:
            self._temps = np.full(len(self.index), self.atf_temperature)
            self.temperatures = PlateView(self.index, self._temps)

    def update(self, t, slips, commanded):
        """Advance the estimate to `t` [s] with the state's `slips` [rad/s] and the pressures
        `commanded` [Pa] in force since the last state; the elements that crossed a threshold
        now: (warned, limited) frozensets of indices."""
        dt, self._t = (0.0 if self._t is None else t - self._t), t
        if not self.temperatures or dt <= 0.0 or commanded is None:
            return NONE_CROSSED, NONE_CROSSED
        prm, (a, b, decay) = self.params, self._mu
        t_atf = self.atf_temperature
        conductance, kiss = prm.plate_conductance, prm.kiss_pressure
        if dt != self._decay_dt:   # the same each state at a fixed rate: made once
            self._decay_dt = dt
            self._decay_factor = math.exp(-conductance * dt / prm.plate_heat_capacity)
        decay_factor = self._decay_factor
        warn, limit = prm.warn_temperature, prm.limit_temperature
        hot = self.hot
        if self._compiled:   # the loop below in C (kernel/plates.c), the same doubles
            key = (t_atf, dt)   # what moves of its coefficients: the ATF read, the tick
            if key != self._coef_key:
                self._coef_key = key
                self._coef[:] = (a, b, decay, t_atf, conductance, kiss, decay_factor, dt,
                                 prm.plate_heat_capacity)
            hottest = _control_kernel.plates_advance(self._temps, self._index,
                                                     self._c_f_modelled, slips, commanded,
                                                     self._coef)
            if not hot and not hottest > warn:   # nothing near a threshold: every state but a few
                return NONE_CROSSED, NONE_CROSSED
            return self._thresholds(self._temps.tolist(), warn, limit)
        temps, c_f = self._temps.tolist(), self._c_f
        for k, i in enumerate(self.index):
            slip = slips[i]
            # no slip or no clamp (not above the kiss point): no power
            if slip != 0.0 and commanded[i] > kiss:
                slip = abs(slip)
                power = (a + b * math.exp(-decay * slip)) * c_f[i] * (commanded[i] - kiss) * slip
            else:
                power = 0.0
            temp = temps[k]
            # exact for the power held over the tick: towards T_atf + P/G
            if conductance > 0.0:
                target = t_atf + power / conductance
                temp = target + (temp - target) * decay_factor
            else:
                temp += power * dt / prm.plate_heat_capacity
            temps[k] = temp
        self._temps[:] = temps
        return self._thresholds(temps, warn, limit)

    def _thresholds(self, temps, warn, limit):
        """The elements that crossed a threshold with the plates at `temps` (in `index`
        order): (warned, limited); the hot set follows, with its hysteresis."""
        prm, hot = self.params, self.hot
        warned = limited = NONE_CROSSED   # a set of their own once an element crosses
        for i, temp in zip(self.index, temps):
            if temp > warn:   # (the limit is at or above the warning)
                if i not in self.warned:
                    self.warned.add(i)
                    warned = warned | {i}
                if temp > limit and i not in hot:
                    hot.add(i)
                    limited = limited | {i}
            if hot and i in hot and temp < limit - prm.protection_hysteresis:
                hot.discard(i)
        return warned, limited


#: What :meth:`PlateTemperatures.update` gives when no element crossed a threshold.
NONE_CROSSED = frozenset()


class PlateView(MutableMapping):
    """The plates' estimate by element index [degC], read from and written to the array the
    update advances (``index``'s order)."""

    def __init__(self, index, temps):
        self._at = {i: k for k, i in enumerate(index)}
        self._temps = temps

    def __getitem__(self, i):
        return float(self._temps[self._at[i]])

    def __setitem__(self, i, value):
        self._temps[self._at[i]] = value

    def __delitem__(self, i):
        raise TypeError("a plate's estimate cannot be removed")

    def __iter__(self):
        return iter(self._at)

    def __len__(self):
        return len(self._at)

#: The prefix of the temperature parameters among the controller's (``temperature_fill_...``).
TEMPERATURE_PREFIX = "temperature_"
#: TemperatureParams' fields that are tables' columns (sequences of numbers).
TABLE_FIELDS = ("fill_temperatures", "fill_time_factors", "fill_pressure_factors")


def temperature_params(values, prefix=TEMPERATURE_PREFIX):
    """TemperatureParams from a parameter mapping (``temperature_<field>`` keys, as a params
    set or the node has them; others ignored, missing ones at their defaults).

    Raises
    ------
    ConfigError
        Naming the parameter and its value.
    """
    out = {}
    for name in TemperatureParams.__dataclass_fields__:
        key = prefix + name
        if key not in values or values[key] is None:
            continue
        value = values[key]
        try:
            out[name] = (tuple(float(v) for v in value) if name in TABLE_FIELDS
                         else float(value))
        except (TypeError, ValueError):
            what = "a list of numbers" if name in TABLE_FIELDS else "a number"
            raise ConfigError(f"{key}: expected {what}, got {value!r}") from None
    return TemperatureParams(**out)
