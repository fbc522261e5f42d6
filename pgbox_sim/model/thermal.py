"""Temperatures in the plant (docs/model.md section 9): a lumped plate temperature per friction
element and the ATF sump, and what they change in the plant (friction, fill, lag, drag).

The network, per step ``dt`` (backward Euler, which keeps its energy exactly: what the sources
put in is what the heat capacities store plus what the cooler takes out)::

    C_i (T_i' - T_i) / dt = P_i - G_i(q) (T_i' - T_atf')                  each element i
    C_atf (T_atf' - T_atf) / dt = sum_i G_i(q) (T_i' - T_atf') + P_conv + P_drag
                                  - G_cooler (T_atf' - T_ambient)

* ``P_i`` [W]: the element's friction loss |T * slip| (its drag excluded), the mean over the
  step of its values at the step's start and end (the trapezoid the energy balance integrates);
* ``G_i(q) = G0_i + g_i * q`` [W/K]: plate to ATF, rising with the cooling (lube) flow ``q``
  [m^3/s], a table over the pump's (engine's) speed;
* ``P_conv`` [W]: the torque converter's loss, T_pump w_pump - T_turbine w_turbine;
* ``P_drag`` [W]: the drag of the open elements, c_drag(T_atf) * slip^2 (sheared oil heats the
  oil); the drag torque itself acts in the model as a slipping element's torque does.

What the temperatures change, each a table: the friction coefficients of an element x
``friction_factor(T_i)`` (its capacity and its sliding torque); the fill flow of every actuator
x ``fill_flow_factor(T_atf)`` and its pressure lag's time constant x
``time_constant_factor(T_atf)`` (cold oil is viscous); the drag coefficient ``drag(T_atf)``
[N*m/(rad/s)] of every open element with a plate model.
"""
from dataclasses import dataclass

import numpy as np

from . import step_kernel
from .tables import Table
from .validate import ConfigError, celsius, mapping, non_negative, positive

ELEMENT_FIELDS = ("heat_capacity", "conductance", "conductance_per_flow")
TOP_FIELDS = ("ambient_temperature", "atf", "cooling_flow", "elements", "friction_factor",
              "fill_flow_factor", "time_constant_factor", "drag")


@dataclass(frozen=True)
class PlateData:
    """One element's plates (SI units, temperatures in degC)."""

    heat_capacity: float         # [J/K] steel and friction plates of the pack
    conductance: float           # [W/K] to the ATF without cooling flow
    conductance_per_flow: float  # [W/K per m^3/s] added by the cooling flow


@dataclass(frozen=True)
class ThermalData:
    """The thermal section of a powertrain file; see the module docstring."""

    ambient_temperature: float   # [degC] the cooler's sink
    initial_temperature: float   # [degC] of the ATF and the plates where a run names none
    atf_heat_capacity: float     # [J/K] the sump's oil with the case share that follows it
    cooler_conductance: float    # [W/K] ATF to the sink
    cooling_flow: Table          # [m^3/s] per pack against the pump's speed [rad/s]
    plates: dict                 # element name -> PlateData
    friction_factor: Table       # x mu against plate temperature [degC]
    fill_flow_factor: Table      # x fill flow against ATF temperature [degC]
    time_constant_factor: Table  # x pressure lag time constant against ATF temperature [degC]
    drag: Table                  # [N*m/(rad/s)] of an open element against ATF temperature


def _table(data, field, check, default):
    if data is None:
        return default
    return Table.from_points(data, field, check_y=check, min_points=1)


def thermal_from_dict(data, element_names, field="thermal"):
    """Read a ``thermal:`` section; `element_names` are the elements that may have plates.

    Raises
    ------
    ConfigError
        On any invalid field, naming it and the value.
    """
    mapping(data, field, required=("atf", "elements"), optional=TOP_FIELDS)
    atf = mapping(data["atf"], f"{field}.atf", required=("heat_capacity", "cooler_conductance"),
                  optional=("initial_temperature",))
    elements = mapping(data["elements"], f"{field}.elements",
                       optional=("defaults", *element_names))
    defaults = mapping(elements.get("defaults") or {}, f"{field}.elements.defaults",
                       optional=ELEMENT_FIELDS)
    plates = {}
    for name in element_names:
        if name not in elements:
            continue
        f = f"{field}.elements.{name}"
        values = {**defaults, **mapping(elements[name] or {}, f, optional=ELEMENT_FIELDS)}
        missing = [k for k in ELEMENT_FIELDS if k not in values]
        if missing:
            raise ConfigError(f"{f}: missing {missing[0]!r} (give it here or in "
                              f"{field}.elements.defaults)")
        plates[name] = PlateData(
            heat_capacity=positive(values["heat_capacity"], f"{f}.heat_capacity"),
            conductance=non_negative(values["conductance"], f"{f}.conductance"),
            conductance_per_flow=non_negative(values["conductance_per_flow"],
                                              f"{f}.conductance_per_flow"))
    ambient = celsius(data.get("ambient_temperature", 20.0), f"{field}.ambient_temperature")
    initial = celsius(atf.get("initial_temperature", ambient), f"{field}.atf.initial_temperature")
    one = Table([0.0], [1.0])
    return ThermalData(
        ambient_temperature=ambient,
        initial_temperature=initial,
        atf_heat_capacity=positive(atf["heat_capacity"], f"{field}.atf.heat_capacity"),
        cooler_conductance=non_negative(atf["cooler_conductance"],
                                        f"{field}.atf.cooler_conductance"),
        cooling_flow=_table(data.get("cooling_flow"), f"{field}.cooling_flow", non_negative,
                            Table([0.0], [0.0])),
        plates=plates,
        friction_factor=_table(data.get("friction_factor"), f"{field}.friction_factor",
                               positive, one),
        fill_flow_factor=_table(data.get("fill_flow_factor"), f"{field}.fill_flow_factor",
                                positive, one),
        time_constant_factor=_table(data.get("time_constant_factor"),
                                    f"{field}.time_constant_factor", positive, one),
        drag=_table(data.get("drag"), f"{field}.drag", non_negative, Table([0.0], [0.0])))


class ThermalNetwork:
    """The temperatures of one run: plates of the elements `index` (gearbox indices, in the
    order of ``data.plates``) and the ATF, stepped by :meth:`advance_heat`.

    Parameters
    ----------
    data : ThermalData
    index : sequence of int
        Gearbox element index of each plate, in ``data.plates`` order.
    atf_temperature : float, optional
        [degC] at the start, of the ATF and every plate (default: ``initial_temperature``).
    """

    def __init__(self, data, index, atf_temperature=None):
        self.data = data
        self.index = list(index)
        self.names = list(data.plates)
        self._plates = [data.plates[n] for n in self.names]
        flow = data.cooling_flow   # the constants of step_kernel.heat_step
        self._con = np.array([len(self._plates), data.atf_heat_capacity,
                              data.cooler_conductance, data.ambient_temperature,
                              *(v for p in self._plates for v in (
                                  p.conductance, p.conductance_per_flow, p.heat_capacity)),
                              len(flow.xs), *flow.xs, *flow.ys], dtype=float)
        self.reset(atf_temperature)

    def reset(self, atf_temperature=None):
        """Every temperature at `atf_temperature` [degC] (default: the section's initial
        temperature); no heat yet."""
        t0 = self.data.initial_temperature if atf_temperature is None else \
            celsius(atf_temperature, "initial.atf_temperature")
        self.atf_temperature = t0
        self.plate_temperatures = [t0] * len(self._plates)
        self.heat_in = 0.0             # [J] from the sources since the reset
        self.heat_out = 0.0            # [J] to the cooler's sink since the reset

    def stored_heat(self, reference):
        """[J] the heat capacities hold above `reference` [degC]."""
        d = self.data
        return (d.atf_heat_capacity * (self.atf_temperature - reference)
                + sum(p.heat_capacity * (t - reference)
                      for p, t in zip(self._plates, self.plate_temperatures)))

    def take_heat(self, heat, dt, pump_speed):
        """:meth:`advance_heat` with the heat [J] accumulated in `heat` (float64: each plate's
        in ``index`` order, then the ATF's), which is zeroed: one compiled call
        (:func:`step_kernel.heat_step`, the same operations in the same order) where the
        kernel is built."""
        if step_kernel.heat_step is not None:
            t_atf, gained, lost, self.plate_temperatures = step_kernel.heat_step(
                self._con, self.plate_temperatures, heat, dt, pump_speed, self.atf_temperature)
            self.atf_temperature = t_atf
            self.heat_in += gained
            self.heat_out += lost
            return
        n = len(self._plates)
        taken = heat[:n + 1].tolist()
        heat[:n + 1] = 0.0
        self.advance_heat(dt, taken[:-1], taken[-1], pump_speed)

    def advance_heat(self, dt, plate_heat, atf_heat, pump_speed):
        """One step of `dt` [s] taking the heat [J] each plate (``index`` order) and the ATF
        got over it (the sources' integral over the step), the cooling flow at `pump_speed`
        [rad/s]."""
        d = self.data
        q = d.cooling_flow(abs(pump_speed))
        t_atf = self.atf_temperature
        num = d.atf_heat_capacity / dt * t_atf + atf_heat / dt \
            + d.cooler_conductance * d.ambient_temperature
        den = d.atf_heat_capacity / dt + d.cooler_conductance
        alphas, betas, sources = [], [], atf_heat / dt
        for plate, t, heat in zip(self._plates, self.plate_temperatures, plate_heat):
            g = plate.conductance + plate.conductance_per_flow * q
            c = plate.heat_capacity / dt
            power = heat / dt
            sources += power
            alpha, beta = (c * t + power) / (c + g), g / (c + g)
            num += g * alpha
            den += g * (1.0 - beta)
            alphas.append(alpha)
            betas.append(beta)
        t_atf = num / den
        self.atf_temperature = t_atf
        self.plate_temperatures = [a + b * t_atf for a, b in zip(alphas, betas)]
        self.heat_in += sources * dt
        self.heat_out += d.cooler_conductance * (t_atf - d.ambient_temperature) * dt

    # ---- what the temperatures change ---------------------------------------------------
    def hydraulic_factors(self):
        """(x fill flow, x lag time constant) of every actuator at the ATF's temperature."""
        t = self.atf_temperature
        return self.data.fill_flow_factor(t), self.data.time_constant_factor(t)

    def drag_coefficient(self):
        """[N*m/(rad/s)] of an open element at the ATF's temperature."""
        return self.data.drag(self.atf_temperature)

