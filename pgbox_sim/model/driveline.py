"""The driveline between the gearbox output and the car body (docs/model.md section 10):
torsionally compliant shafts, the driven wheels' inertia and tyres with longitudinal slip, so
that the car is driven through the tyre force and the shift is felt as the body's acceleration.

Everything is reflected to the gearbox output's speed through the final drive i (as the
vehicle's mass already is: m r^2 / i^2), and enters the one constrained system as data:

* two members: ``wheels`` (the driven wheels, hubs, discs; J_w / i^2) and ``body`` (the car's
  translating mass, m r^2 / i^2), free of the planetary sets;
* two compliances beside the paper's shaft: ``shafts`` from the output to the wheels (output
  shaft, propshaft and half-shafts in series: stiffness k_s / i^2, damping d_s / i^2, given
  at the wheels), and ``tyres`` from the wheels to the body, whose torque state is the tread's
  deflection force (stiffness c_t = (C_x / sigma) r^2 / i^2, damping d_t r^2 / i^2);
* the tyre's slip law and relaxation as two non-stiff forcing terms (:meth:`Tyre.forcing`).

The tyre (the transient-slip model with a relaxation length, Pacejka, *Tire and Vehicle
Dynamics*, ch. 7): the tread's deflection u [m] follows ``du/dt = (r w_wheel - v) - |v| u /
sigma``; its slip is kappa = u / sigma and the force it passes is ``F = F_max tanh(C_x kappa /
F_max)`` (slip stiffness C_x at small slip, saturating at F_max = mu N) plus the carcass
damping d_t du/dt. In steady rolling kappa is the kinematic slip (r w - v) / |v|; at standstill
the tread is a spring (a parked car on a grade stands still on it). The final drive's loss
stays in the road load (vehicle.py); the differential splits the torque equally (straight-line
driving: both driven wheels as one).
"""
import math
from dataclasses import dataclass

import numpy as np

from .validate import ConfigError, mapping, non_negative, positive

WHEELS = "wheels"     # the driven wheels' member
BODY = "body"         # the car body's member (its translating mass)
SHAFTS = "shafts"     # the output-to-wheels compliance
TYRES = "tyres"       # the wheels-to-body compliance (the tread)
#: [m/s] below this body speed the reported slip is the tread's (u / sigma), which it is anyway
SLIP_SPEED_FLOOR = 0.1


@dataclass(frozen=True)
class DrivelineData:
    """The driveline section of a powertrain file (see :func:`driveline_from_dict`)."""

    shaft_stiffness: float    # [N*m/rad] at the wheels, the shafts in series, both sides
    shaft_damping: float      # [N*m*s/rad] at the wheels
    wheel_inertia: float      # [kg*m^2] the driven wheels with hubs and discs, together
    slip_stiffness: float     # C_x [N per unit slip] of the driven tyres together
    friction: float           # mu: peak friction coefficient of tyre and road
    relaxation_length: float  # sigma [m]
    tyre_damping: float       # d_t [N*s/m] of the tread's deflection
    driven_load: float        # share 0..1 of the car's weight on the driven wheels


def driveline_from_dict(data, field="driveline"):
    """Read a driveline section (every value SI; see :class:`DrivelineData`)."""
    mapping(data, field, required=("shafts", "wheel_inertia", "tyres", "driven_load"))
    shafts = mapping(data["shafts"], f"{field}.shafts", required=("stiffness", "damping"))
    tyres = mapping(data["tyres"], f"{field}.tyres",
                    required=("slip_stiffness", "friction", "relaxation_length", "damping"))
    share = positive(data["driven_load"], f"{field}.driven_load")
    if share > 1.0:
        raise ConfigError(f"{field}.driven_load: {data['driven_load']!r} is above 1 (the share "
                          "of the car's weight on the driven wheels)")
    return DrivelineData(
        shaft_stiffness=positive(shafts["stiffness"], f"{field}.shafts.stiffness"),
        shaft_damping=non_negative(shafts["damping"], f"{field}.shafts.damping"),
        wheel_inertia=positive(data["wheel_inertia"], f"{field}.wheel_inertia"),
        slip_stiffness=positive(tyres["slip_stiffness"], f"{field}.tyres.slip_stiffness"),
        friction=positive(tyres["friction"], f"{field}.tyres.friction"),
        relaxation_length=positive(tyres["relaxation_length"],
                                   f"{field}.tyres.relaxation_length"),
        tyre_damping=non_negative(tyres["damping"], f"{field}.tyres.damping"),
        driven_load=share)


class Tyre:
    """The tyres as the model sees them, reflected to the output's speed; see the module
    docstring. `vehicle` is the VehicleData (radius, final drive, mass)."""

    def __init__(self, data, vehicle, gravity=9.81):
        r, i = vehicle.wheel_radius, vehicle.final_drive
        self.data, self.vehicle = data, vehicle
        self.scale = r / i                       # [m/rad]: force -> reflected torque, w -> v
        self.force_max = data.friction * data.driven_load * vehicle.mass * gravity   # [N]
        self.torque_max = self.force_max * self.scale                                # [N*m]
        self.stiffness = data.slip_stiffness / data.relaxation_length * self.scale ** 2
        self.damping = data.tyre_damping * self.scale ** 2
        self.relax_per_speed = self.scale / data.relaxation_length   # |w_body| -> |v| / sigma
        self.damping_over_stiffness = self.damping / self.stiffness  # [s]

    def force(self, state):
        """The slip force [N] of the tread whose torque state is `state` [N*m] (no damping)."""
        t_max = self.torque_max
        return t_max * math.tanh(state / t_max) / self.scale

    def slip(self, state):
        """The tyre's slip kappa of torque state `state` [N*m]: u / sigma, from the law's
        linear part (C_x kappa is the tread's linear force)."""
        return state / self.scale / self.data.slip_stiffness

    def law_slip(self, force):
        """The steady slip at traction `force` [N]: the inverse of the saturating law,
        (F_max / C_x) atanh(F / F_max)."""
        return self.force_max / self.data.slip_stiffness * math.atanh(force / self.force_max)

    def forcing(self, w_body, state):
        """The two forcing terms [N*m, N*m/s] at body speed `w_body` [rad/s, reflected] and
        tread torque state `state` [N*m]: the torque that turns the linear tread into the
        saturating one and moves its damping onto the deflection's rate (on the wheels +, the
        body -), and the relaxation -|v|/sigma * state on the state itself."""
        t_max = self.torque_max
        relax = self.relax_per_speed * abs(w_body)
        return (state - t_max * math.tanh(state / t_max)
                + self.damping_over_stiffness * relax * state, -relax * state)

    def kernel_section(self, wheels, body, state_index, u_index):
        """The tyre as the compiled step reads it (step_kernel.constants)."""
        return [float(wheels), float(body), float(state_index), float(u_index),
                self.torque_max, self.relax_per_speed, self.damping_over_stiffness]

    def stored_energy(self, state):
        """[J] in the tread's saturating spring at torque state `state` [N*m]."""
        t_max = self.torque_max
        x = abs(state) / t_max
        # ln cosh x without overflow
        return t_max * t_max / self.stiffness * (x + math.log1p(math.exp(-2.0 * x)) - math.log(2.0))


def driveline_augment(driveline, vehicle, data, inertias, augment):
    """Add the driveline's members, compliances and forcing to gearbox mapping `data` and the
    powertrain's `augment` (powertrain._with_parts); returns the :class:`Tyre`."""
    for reserved in (WHEELS, BODY):
        if reserved in inertias:
            raise ConfigError(f"driveline: the gearbox already has a member named {reserved!r}, "
                              "which the driveline adds")
    i = vehicle.final_drive
    tyre = Tyre(driveline, vehicle)
    out = inertias[data["output"]]
    # the part of the output's inertia that stood in for a car: the body carries the car now
    out["inertia"] = float(out["inertia"]) - float(out.pop("stand_in", 0.0))
    data["inertias"] += [{"name": WHEELS, "inertia": driveline.wheel_inertia / i ** 2},
                         {"name": BODY, "inertia": vehicle.reflected_inertia}]
    if data.get("generalized_speeds"):
        data["generalized_speeds"] = [*data["generalized_speeds"], WHEELS, BODY]
    augment["compliances"] = [
        {"name": SHAFTS, "from": data["output"], "to": WHEELS,
         "stiffness": driveline.shaft_stiffness / i ** 2,
         "damping": driveline.shaft_damping / i ** 2, "torque_factor": i},
        {"name": TYRES, "from": WHEELS, "to": BODY, "stiffness": tyre.stiffness,
         "damping": tyre.damping}]
    augment["load"] = BODY
    rates = [None] * len(augment["extra_torques"])
    augment["extra_torques"] += [{WHEELS: 1.0, BODY: -1.0}, {}]
    augment["extra_rates"] = rates + [None, TYRES]
    return tyre


def first_mode(gearbox, gear, tyre=None, speed=0.0, lockup=True):
    """The driveline's first torsional mode (shuffle) in gear id `gear` with the lock-up
    closed (`lockup` False: open, the engine left out behind the converter, whose torques are
    no spring): the lowest oscillating eigenvalue of the constrained system's state matrix,
    linearised about body speed `speed` [m/s] (with `tyre`, the :class:`Tyre`, its
    relaxation |v| / sigma acts on the tread's state; without it, or at standstill, the tread
    is a spring and a damper).

    Returns
    -------
    tuple of float or None
        (damped frequency Im(lambda) / 2 pi [Hz], damping ratio -Re(lambda) / |lambda|), or
        None where the system has no oscillating mode or no compliances.
    """
    from .modes import ModeTable   # a table for one mode: built on first use
    if not gearbox.compliances or gear not in gearbox.gears:
        return None
    mask = sum(1 << i for i in set(gearbox.gears[gear]) | set(gearbox.lockup if lockup else ()))
    table = ModeTable(gearbox, 1e-3, eager=False)
    mode = table.mode(mask)
    A = mode.A
    if tyre is not None and speed:
        # d(forcing)/d(tread state) at the speed (the tyre's terms are the last two of u)
        relax = tyre.relax_per_speed * abs(speed) / tyre.scale
        du = np.zeros((table.nu, table.m))
        du[-2, -1] = tyre.damping_over_stiffness * relax
        du[-1, -1] = -relax
        A = A + mode.Bu @ du
    eig = np.linalg.eigvals(A)
    eig = eig[eig.imag > 1e-6 * np.abs(eig).max()]
    if not eig.size:
        return None
    lowest = eig[np.argmin(np.abs(eig))]
    return float(lowest.imag / (2.0 * np.pi)), float(-lowest.real / abs(lowest))
