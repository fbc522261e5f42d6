"""The engine as the transmission controller sees it: full-load and drag (closed-throttle)
torque against speed, the pedal between them, an idle governor, a torque-reduction request
with a first-order response and a floor, and a fuel cut at the rev limit.

Its torque at a speed is evaluated inside the model step (it is speed-dependent); its states
(the governor's integral, the reduction actually in force, the fuel cut) advance once per step.
"""
import math
from dataclasses import dataclass

from .tables import Table
from .validate import ConfigError, mapping, non_negative, number, positive

PEDAL_IDLE = 0.01  # pedal below this: the idle governor holds idle speed


@dataclass(frozen=True)
class EngineData:
    """The engine section of a powertrain file (see :func:`engine_from_dict`)."""

    inertia: float           # crank, flywheel, converter pump excluded [kg*m^2]
    full_load: Table         # torque at full pedal [N*m] against speed [rad/s]
    drag: Table              # torque at closed throttle [N*m] (negative) against speed [rad/s]
    idle_speed: float        # [rad/s]
    idle_kp: float           # governor P gain [N*m/(rad/s)]
    idle_ki: float           # governor I gain [N*m/rad]
    reduction_time_constant: float  # [s] of the torque-reduction response (spark retard)
    reduction_floor: float   # [N*m] the lowest torque a reduction brings the engine to
    rev_limit: float         # [rad/s] fuel cut above
    rev_limit_hysteresis: float  # [rad/s] fuel back below rev_limit - this


def engine_from_dict(data, field="engine"):
    """Read an engine section: inertia, full_load and drag tables ``[[w, T], ...]``,
    idle_speed, idle_governor {kp, ki}, torque_reduction {time_constant, floor}, rev_limit and
    rev_limit_hysteresis."""
    mapping(data, field, required=("inertia", "full_load", "drag", "idle_speed", "rev_limit"),
            optional=("idle_governor", "torque_reduction", "rev_limit_hysteresis"))
    gov = mapping(data.get("idle_governor", {"kp": 2.0, "ki": 20.0}), f"{field}.idle_governor",
                  required=("kp", "ki"))
    red = mapping(data.get("torque_reduction", {"time_constant": 0.02, "floor": 0.0}),
                  f"{field}.torque_reduction", required=("time_constant", "floor"))
    full = Table.from_points(data["full_load"], f"{field}.full_load")
    drag = Table.from_points(data["drag"], f"{field}.drag")
    for w, t_full in zip(full.xs, full.ys):
        if t_full < drag(w):
            raise ConfigError(f"{field}.full_load: {t_full:g} N*m at {w:g} rad/s is below the "
                              f"drag torque there ({drag(w):g} N*m)")
    out = EngineData(
        inertia=positive(data["inertia"], f"{field}.inertia"), full_load=full, drag=drag,
        idle_speed=positive(data["idle_speed"], f"{field}.idle_speed"),
        idle_kp=non_negative(gov["kp"], f"{field}.idle_governor.kp"),
        idle_ki=non_negative(gov["ki"], f"{field}.idle_governor.ki"),
        reduction_time_constant=positive(red["time_constant"],
                                         f"{field}.torque_reduction.time_constant"),
        reduction_floor=number(red["floor"], f"{field}.torque_reduction.floor"),
        rev_limit=positive(data["rev_limit"], f"{field}.rev_limit"),
        rev_limit_hysteresis=non_negative(data.get("rev_limit_hysteresis", 20.0),
                                          f"{field}.rev_limit_hysteresis"))
    if out.idle_speed >= out.rev_limit:
        raise ConfigError(f"{field}.idle_speed: {out.idle_speed:g} rad/s is not below the rev "
                          f"limit {out.rev_limit:g} rad/s")
    return out


class Engine:
    """The engine's torque and its slow states.

    Inputs (set with :meth:`set_inputs`): pedal 0..1 and the controller's torque-reduction
    request [N*m, >= 0], held until changed.
    """

    def __init__(self, data):
        self.data = data
        self._step = self._reduction_decay = None   # [s], the reduction's decay over it
        self.reset()

    def reset(self):
        self.pedal = 0.0
        self.reduction_request = 0.0   # [N*m]
        self.reduction = 0.0           # [N*m] in force (first-order response)
        self.governor_integral = 0.0   # [rad]
        self.fuel_cut = False
        self._governor = 0.0           # [N*m] the governor's torque this step

    def set_inputs(self, pedal=None, reduction=None):
        """Pedal position 0..1 and torque-reduction request [N*m] (None: unchanged)."""
        if pedal is not None:
            self.pedal = min(1.0, max(0.0, float(pedal)))
        if reduction is not None:
            self.reduction_request = max(0.0, float(reduction))

    def advance(self, dt, speed):
        """Advance the slow states over a step `dt` [s] from engine speed `speed` [rad/s]: the
        reduction's exact first-order response, the governor, the fuel cut."""
        d = self.data
        if dt != self._step:   # the same step every time at a fixed rate: made once
            self._step, self._reduction_decay = dt, math.exp(-dt / d.reduction_time_constant)
        a = self._reduction_decay
        self.reduction = self.reduction_request + (self.reduction - self.reduction_request) * a
        if speed > d.rev_limit:
            self.fuel_cut = True
        elif speed < d.rev_limit - d.rev_limit_hysteresis:
            self.fuel_cut = False
        if self.pedal < PEDAL_IDLE:
            error = d.idle_speed - speed
            room = d.full_load(speed) - d.drag(speed)
            gov = d.idle_kp * error + d.idle_ki * (self.governor_integral + error * dt)
            if 0.0 < gov < room:   # anti-windup: integrate only while not saturated
                self.governor_integral += error * dt
            self._governor = min(room, max(0.0, gov))
        else:
            self.governor_integral = 0.0
            self._governor = 0.0

    def torque_state(self):
        """What :meth:`torque` depends on besides the speed: (pedal, governor torque [N*m],
        reduction in force [N*m], fuel cut)."""
        return self.pedal, self._governor, self.reduction, self.fuel_cut

    def torque(self, speed):
        """Engine torque [N*m] at `speed` [rad/s] with the states in force."""
        d = self.data
        drag = d.drag(speed)
        if self.fuel_cut:
            return drag
        demand = drag + self.pedal * (d.full_load(speed) - drag) + self._governor
        if self.reduction > 0.0 and demand > d.reduction_floor:
            return max(d.reduction_floor, demand - self.reduction)
        return demand
