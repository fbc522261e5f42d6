"""The hydrodynamic torque converter between the engine (pump) and the gearbox input (turbine).

Drive (pump faster than turbine, speed ratio SR = w_turbine / w_pump < 1): the pump absorbs
T_pump = (w_pump / K(SR))^2, K the capacity factor [rad/s / sqrt(N*m)]; the turbine gets
T_turbine = TR(SR) * T_pump, TR the torque ratio (> 1 below the coupling point, where the stator
carries the difference; 1 from the coupling point on). Coast (turbine faster: reverse flow):
the roles swap, T_pump = -(w_turbine / K(SR'))^2 with SR' = w_pump / w_turbine, and the
turbine's torque equals the pump's (the stator freewheels). The capacity tables end at
SR = 1 with zero torque (1/K^2 -> 0), so both branches meet there.

The lock-up clutch ``TCC`` is not here: it is a friction element between the two in the model.
"""
from dataclasses import dataclass

from .tables import Table
from .validate import ConfigError, mapping, positive

SPEED_FLOOR = 1e-6  # [rad/s] both members at rest: no torque


@dataclass(frozen=True)
class ConverterData:
    """The converter section of a powertrain file (see :func:`converter_from_dict`)."""

    pump_inertia: float      # [kg*m^2], added to the engine member
    turbine_inertia: float   # [kg*m^2], added to the gearbox input member
    coefficient: Table       # 1/K^2 [N*m/(rad/s)^2] against SR in [0, 1], 0 at SR = 1
    torque_ratio: Table      # TR against SR
    lockup_c_F: float        # c_F [m^3] of the lock-up clutch TCC
    coupling_point: float    # SR where TR reaches 1

    def torques(self, w_pump, w_turbine):
        """(T_pump [N*m] opposing the pump, T_turbine [N*m] driving the turbine)."""
        if abs(w_pump) < SPEED_FLOOR and abs(w_turbine) < SPEED_FLOOR:
            return 0.0, 0.0
        if w_pump >= w_turbine:           # drive (or the turbine held or turning back)
            if w_pump <= 0.0:             # both backwards: pumping against the flow
                return 0.0, 0.0
            sr = max(0.0, w_turbine / w_pump)
            t_pump = self.coefficient(sr) * w_pump * w_pump
            return t_pump, self.torque_ratio(sr) * t_pump
        if w_turbine <= 0.0:
            return 0.0, 0.0
        sr = max(0.0, w_pump / w_turbine)   # coast: the turbine drives the pump
        t = -self.coefficient(sr) * w_turbine * w_turbine
        return t, t


def converter_from_dict(data, field="converter"):
    """Read a converter section: pump_inertia, turbine_inertia, capacity_factor
    ``[[SR, K], ...]`` with SR in [0, 1) and K [rad/s / sqrt(N*m)], torque_ratio
    ``[[SR, TR], ...]``, lockup_clutch {c_F}."""
    mapping(data, field, required=("pump_inertia", "turbine_inertia", "capacity_factor",
                                   "torque_ratio", "lockup_clutch"))
    cap = Table.from_points(data["capacity_factor"], f"{field}.capacity_factor", positive)
    if cap.xs[0] != 0.0 or cap.xs[-1] >= 1.0:
        raise ConfigError(f"{field}.capacity_factor: speed ratios must run from 0 to below 1 "
                          f"(the torque is 0 at 1), got {cap.xs[0]:g}..{cap.xs[-1]:g}")
    coefficient = Table(cap.xs + [1.0], [1.0 / (k * k) for k in cap.ys] + [0.0])
    tr = Table.from_points(data["torque_ratio"], f"{field}.torque_ratio", positive)
    if tr(1.0) != 1.0 or any(b > a + 1e-12 for a, b in zip(tr.ys, tr.ys[1:])):
        raise ConfigError(f"{field}.torque_ratio: must fall with the speed ratio to 1 at the "
                          "coupling point and stay 1 (the stator freewheels)")
    coupling = next(x for x, y in zip(tr.xs, tr.ys) if y <= 1.0)
    lockup = mapping(data["lockup_clutch"], f"{field}.lockup_clutch", required=("c_F",))
    return ConverterData(
        pump_inertia=positive(data["pump_inertia"], f"{field}.pump_inertia"),
        turbine_inertia=positive(data["turbine_inertia"], f"{field}.turbine_inertia"),
        coefficient=coefficient, torque_ratio=tr,
        lockup_c_F=positive(lockup["c_F"], f"{field}.lockup_clutch.c_F"),
        coupling_point=coupling)
