"""The vehicle behind the gearbox output: its inertia reflected onto the output member, the road
load from its speed every step, the road grade and the service brake as inputs.

Road load at the wheels F = m g (f_r cos(theta) s(v) + sin(theta)) + 1/2 rho c_dA v |v|, with
theta = atan(grade), s(v) a smooth sign (v / sqrt(v^2 + v0^2), v0 = 0.05 m/s: rolling resistance
fades out at standstill instead of pushing the car back and forth). At the gearbox output it is
F r / (i eta) while the wheels are driven and F r eta / i while they drive the gearbox back.
The service brake is a friction element ``BRAKE`` on the output member in the model (exact
stick-slip: the car stops and holds on a grade), its capacity the brake torque at the gearbox
output, brake * max_brake_torque / i.
"""
import math
from dataclasses import dataclass
from functools import cached_property

from . import step_kernel
from .validate import mapping, non_negative, positive

G = 9.81              # [m/s^2]
V_SIGN = 0.05         # [m/s] width of the smooth sign of the rolling resistance
BRAKE = "BRAKE"       # the service brake element's name
BRAKE_PRESSURE = 1.0e6   # [Pa] the brake element's "pressure" at full brake


@dataclass(frozen=True)
class VehicleData:
    """The vehicle section of a powertrain file (see :func:`vehicle_from_dict`)."""

    mass: float              # [kg]
    wheel_radius: float      # [m] dynamic rolling radius
    final_drive: float       # i: gearbox output speed / wheel speed
    efficiency: float        # eta of the final drive, 0..1
    rolling_resistance: float  # f_r
    air_density: float       # rho [kg/m^3]
    cd_a: float              # c_d * A [m^2]
    max_brake_torque: float  # [N*m] at the wheels, full brake

    @property
    def reflected_inertia(self):
        """m r^2 / i^2 [kg*m^2]: the car's translating mass seen at the gearbox output."""
        return self.mass * self.wheel_radius ** 2 / self.final_drive ** 2

    def speed(self, w_out):
        """Vehicle speed [m/s] at gearbox output speed `w_out` [rad/s]."""
        return w_out * self.wheel_radius / self.final_drive

    def wheel_force(self, v, grade):
        """Road load [N] at speed `v` [m/s] on `grade` (rise over run, 0.08 = 8 %)."""
        theta = math.atan(grade)
        s = v / math.sqrt(v * v + V_SIGN * V_SIGN)
        return (self.mass * G * (self.rolling_resistance * math.cos(theta) * s + math.sin(theta))
                + 0.5 * self.air_density * self.cd_a * v * abs(v))

    def load_torque(self, w_out, grade):
        """The road load as a torque against the gearbox output [N*m] (asked every step: by
        the compiled kernel where it is built, the same operations in the same order)."""
        if step_kernel.road_load is not None:
            return step_kernel.road_load(self._kernel_section, w_out, grade)
        return self.load_torque_python(w_out, grade)

    @cached_property   # (frozen: made once)
    def _kernel_section(self):
        return (self.mass, G, self.rolling_resistance, self.air_density, self.cd_a,
                self.wheel_radius, self.final_drive, self.efficiency, V_SIGN)

    def load_torque_python(self, w_out, grade):
        """:meth:`load_torque` in Python."""
        force = self.wheel_force(self.speed(w_out), grade)
        torque = force * self.wheel_radius / self.final_drive
        driven = force * w_out >= 0.0
        return torque / self.efficiency if driven else torque * self.efficiency

    def brake_c_F(self, mu_static):
        """c_F [m^3] of the brake element: full brake (at BRAKE_PRESSURE) holds
        max_brake_torque / i at the output."""
        return self.max_brake_torque / self.final_drive / (mu_static * BRAKE_PRESSURE)


def vehicle_from_dict(data, field="vehicle"):
    """Read a vehicle section (every value SI; see :class:`VehicleData`)."""
    names = ("mass", "wheel_radius", "final_drive", "efficiency", "rolling_resistance",
             "air_density", "cd_a", "max_brake_torque")
    mapping(data, field, required=names)
    vals = {n: (positive if n not in ("rolling_resistance", "cd_a") else non_negative)(
        data[n], f"{field}.{n}") for n in names}
    if vals["efficiency"] > 1.0:
        from .validate import ConfigError
        raise ConfigError(f"{field}.efficiency: {data['efficiency']!r} is above 1")
    return VehicleData(**vals)
