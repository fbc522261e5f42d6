"""The powertrain stepped at a fixed step: hydraulics, engine states and road load around the
gearbox simulator (:class:`~pgbox_sim.model.simulator.GearboxSimulator`), which integrates every
member and locates every lock and unlock, the lock-up clutch's and the brake's included.

Per step: the hydraulics turn the setpoints into clamp pressures (exactly over the step), the
engine's slow states advance, the road load is taken at the speed at the step's start, then
the model steps; the sensors integrate the new speeds; the temperatures take the step's losses
and set friction, fill, lag and drag for the next step. Without parts it is the gearbox
simulator unchanged.
"""
import math
import struct
from operator import attrgetter

import numpy as np

from .engine import Engine
from .fault_injection import PlantFaults
from .hydraulics import ActuatorBank
from .powertrain import TCC
from .sensors import TemperatureSensor, make_sensors
from .simulator import GearboxSimulator
from . import step_kernel
from .step_kernel import OUTPUT_FIELDS
from .thermal import ThermalNetwork
from .validate import ConfigError
from .vehicle import BRAKE, BRAKE_PRESSURE

#: The outputs :meth:`PowertrainSimulator.output_writer` adds to the gearbox's: float64 arrays
#: per element [Pa, 0..1], then scalars [rad/s, rad/s, m/s, m/s^2], then the temperatures
#: [degC] (the ATF's, each element's plates': NaN without a thermal section or a plate model),
#: then the driveline's [m/s^3, N*m, rad/s, 1] (:data:`DRIVELINE_OUTPUTS`).
DRIVELINE_OUTPUTS = ("vehicle_jerk", "half_shaft_torque", "wheel_speed", "tyre_slip")
POWERTRAIN_OUTPUTS = ("setpoints", "fill", "engine_speed", "turbine_speed", "vehicle_speed",
                      "acceleration", "atf_temperature", "clutch_temperatures",
                      *DRIVELINE_OUTPUTS)
_F64 = struct.Struct("<d")
#: [K] a temperature moves this far from where its effects were last set before they are set
#: anew (friction, fill, lag, drag change by some 0.1 % over it; a step moves it by mK)
APPLY_STEP_K = 0.05
#: [s] the thermal network's step: it takes the heat of the model's steps since its last one
#: (their losses integrated by the trapezoid at every step), its time constants being seconds
THERMAL_STEP_S = 0.005


def _runs(offsets):
    """``[(struct, offset, a, b)]``: the values a:b of a list written at byte `offset` by one
    pack, for each run of consecutive doubles among `offsets` (None: a value not written)."""
    runs = []   # [offset, count, first index]
    for k, at in enumerate(offsets):
        if at is None:
            continue
        if runs and runs[-1][0] + 8 * runs[-1][1] == at and runs[-1][2] + runs[-1][1] == k:
            runs[-1][1] += 1
        else:
            runs.append([at, 1, k])
    return [(struct.Struct(f"<{n}d"), at, k, k + n) for at, n, k in runs]


class PowertrainSimulator:
    """A :class:`~pgbox_sim.model.powertrain.Powertrain` integrated with a fixed step `dt` [s].

    Inputs, held until changed (:meth:`set_inputs`): pedal 0..1, brake 0..1, road grade (rise
    over run), the controller's torque-reduction request [N*m]. Per step: the pressure
    setpoints [Pa] of the friction elements (what a controller commands).
    """

    def __init__(self, powertrain, dt, modes=None):
        pt = self.powertrain = powertrain
        gb = pt.gearbox
        # member indices read every step (the powertrain's are properties that search names)
        self._engine_at, self._turbine_at = pt.engine_index, pt.turbine_index
        self.engine = Engine(pt.engine) if pt.engine is not None else None
        conv, tyre = pt.converter, pt.tyre
        forcing = {}   # the same torques as the kernel evaluates them (step_kernel)
        parts = []     # (extra torques of speeds and compliance states), in the model's order
        if conv is not None:
            e, t = pt.engine_index, pt.turbine_index
            parts.append(lambda w, states: conv.torques(w[e], w[t]))
            forcing["converter"] = (conv, e, t)
        if tyre is not None:
            body, tread = pt.body_index, gb.n_compliances - 1   # the tyres' state: the last
            parts.append(lambda w, states: tyre.forcing(w[body], states[tread]))
            forcing["tyre"] = tyre.kernel_section(
                pt.wheels_index, body, gb.n_speeds + tread,
                2 + gb.n_clutches + (2 if conv is not None else 0))
        if parts:
            def external(w, states):
                return [v for part in parts for v in part(w, states)]
        else:
            external = None
        if self.engine is not None:
            forcing["engine"] = pt.engine
        self.sim = GearboxSimulator(gb, dt, modes=modes,
                                    input_torque=None if self.engine is None else self.engine.torque,
                                    external_torques=external, kernel_forcing=forcing)
        self.dt = self.sim.dt
        self.brake_index = pt.element(BRAKE)
        self.tcc_index = pt.element(TCC)
        self.pedal = self.brake = self.grade = 0.0
        self.setpoints = [0.0] * gb.n_clutches
        self.actuators = ActuatorBank([], dt)
        self.sensors = {}
        self._sensor_at = []   # (sensor, inertia index of its member)
        self.faults = PlantFaults(self)   # healthy until a fault is injected
        self.sensors_read = False   # whether a sensor took a reading in the last step
        self._v_prev = 0.0        # [m/s] the vehicle's speed at the step's start
        self.acceleration = 0.0   # [m/s^2] of the vehicle
        self.jerk = 0.0           # [m/s^3] of the vehicle
        self._body_at, self._wheels_at = pt.body_index, pt.wheels_index
        self._shaft_factor = gb.compliances[0].torque_factor if gb.compliances else 1.0
        self._parts = pt.has_parts
        nc = gb.n_clutches
        self._fault_capacity = [1.0] * nc     # x friction of each element by faults
        self._thermal_capacity = [1.0] * nc   # x friction by its plates' temperature
        self.thermal = None
        if pt.thermal is not None:
            self.thermal = ThermalNetwork(pt.thermal,
                                          [gb.clutch_index(n) for n in pt.thermal.plates])
        self._oil = (1.0, 1.0)   # the hydraulics' (fill flow, time constant) factors in force
        self._drag = 0.0         # the open elements' drag coefficient in force [N*m/(rad/s)]
        self._applied = None     # (ATF, plates) temperatures [degC] the effects were set at
        self._every = max(1, int(round(THERMAL_STEP_S / self.dt)))   # model steps a thermal step
        # [J] since the thermal step before, per plate then the ATF's; then [W] the same at the
        # last step's end (GearboxSimulator.accumulate_losses)
        self._heat = None
        self._loss_spec = None
        self.atf_sensor = None   # TemperatureSensor, where the sensors have one

    # ---- set-up -------------------------------------------------------------------------
    def reset(self, gear, input_speed, output_speed=None, engine_speed=None, setpoints=None,
              input_torque=None, load_torque=0.0, tcc_locked=False, atf_temperature=None):
        """Start in `gear`: its elements locked (and the lock-up clutch if `tcc_locked`), the
        gearbox input (turbine) at `input_speed` [rad/s], the engine at `engine_speed` (default:
        the turbine's), the hydraulics of every element with a setpoint above its kiss point
        filled and at that pressure; the ATF and every plate at `atf_temperature` [degC]
        (default: the thermal section's ambient; only with one)."""
        if atf_temperature is not None and self.thermal is None:
            raise ConfigError(f"initial.atf_temperature: {atf_temperature!r} given, but the "
                              f"plant {self.powertrain.name!r} has no thermal section")
        pt, gb = self.powertrain, self.powertrain.gearbox
        sp = [0.0] * gb.n_clutches if setpoints is None else [float(v) for v in setpoints]
        if self.brake_index is not None:
            sp[self.brake_index] = 0.0
        self.setpoints = sp
        elements = sorted((gb.clutch_index(name), data) for name, data in pt.actuators.items())
        self.actuators = ActuatorBank([(i, data, sp[i] > data.spring_pressure, sp[i])
                                       for i, data in elements], self.dt)
        clamp = self._clamp(sp, advance=False)
        if self.engine is not None:
            self.engine.reset()
        members, also = {}, ()
        if pt.converter is not None:
            if tcc_locked:
                also = (self.tcc_index,)
            else:
                members = {pt.engine_index: input_speed if engine_speed is None else engine_speed}
        if pt.vehicle is not None:
            load_torque = pt.vehicle.load_torque(
                self._output_speed_guess(gear, input_speed, output_speed), self.grade)
        self.sim.reset(gear, input_speed, output_speed=output_speed, pressures=clamp,
                       input_torque=input_torque, load_torque=load_torque,
                       also_locked=also, member_speeds=members)
        w = self.sim.speeds
        self._v_prev = pt.vehicle.speed(w[self._body_at]) if pt.vehicle is not None else 0.0
        self.acceleration = self.jerk = 0.0
        self._accelerated = False   # no acceleration before the first step: no jerk there
        at = {"engine": self._engine_at, "turbine": self._turbine_at,   # the sensed members
              "output": gb.output_index}
        self.sensors = make_sensors(pt.sensors, pt.sensor_seed,
                                    {name: w[i] for name, i in at.items()})
        self._sensor_at = [(sensor, at[name]) for name, sensor in self.sensors.items()]
        self._sensed = w   # the speeds at the step's start [rad/s]
        self.faults.clear()   # a new run starts healthy
        if self.thermal is not None:
            self.thermal.reset(atf_temperature)
            self._oil, self._drag = None, None   # set anew from the start's temperatures
            self._applied = None
            n = len(self.thermal.index)
            self._heat, self._since = np.zeros(2 * (n + 1)), 0
            self._heat[n + 1:] = math.nan
            converter = pt.converter is not None
            self._loss_spec = self.sim.loss_spec(
                self.thermal.index, self._engine_at if converter else None,
                self._turbine_at if converter else None)
            self._apply_temperatures()
            if pt.atf_sensor is not None:
                self.atf_sensor = TemperatureSensor(pt.atf_sensor, self.thermal.atf_temperature)

    def _output_speed_guess(self, gear, input_speed, output_speed):
        if output_speed is not None:
            return output_speed
        ratio = self.powertrain.gearbox.ratio(gear)
        return input_speed / ratio if ratio else 0.0

    def set_inputs(self, pedal=None, brake=None, grade=None, torque_reduction=None):
        """Driver and road inputs, and the controller's torque-reduction request [N*m]."""
        if pedal is not None:
            self.pedal = min(1.0, max(0.0, float(pedal)))
        if brake is not None:
            self.brake = min(1.0, max(0.0, float(brake)))
        if grade is not None:
            self.grade = float(grade)
        if self.engine is not None:
            if torque_reduction is not None and self.faults.active:
                torque_reduction = self.faults.torque_reduction(float(torque_reduction),
                                                                self.sim.t)
            self.engine.set_inputs(pedal=pedal, reduction=torque_reduction)

    # ---- one step -----------------------------------------------------------------------
    def step(self, setpoints, input_torque=None, load_torque=None):
        """Advance one step with the friction elements' pressure setpoints [Pa] (config order;
        the brake's and one-way clutches' entries are ignored). `input_torque` [N*m] overrides
        the engine (or the characteristic); `load_torque` [N*m] is used only without a
        vehicle."""
        pt, sim, faults = self.powertrain, self.sim, self.faults
        if faults.injected or faults.active:
            faults.update(sim.t)
        if not self._parts:   # the gearbox alone: exactly its own step
            self.setpoints = setpoints
            if faults.valves:
                setpoints = faults.valve_pressures(list(setpoints))
            return sim.step(setpoints, input_torque, load_torque)
        sp = list(setpoints)
        if self.brake_index is not None:
            sp[self.brake_index] = 0.0
        self.setpoints = sp
        clamp = self._clamp(sp, advance=True)
        w = sim.speeds
        if self.engine is not None:
            self.engine.advance(self.dt, w[self._engine_at])
            sim.set_engine_state(self.engine.torque_state())
        if pt.vehicle is not None:
            load_torque = pt.vehicle.load_torque(w[self._body_at], self.grade)
        sim.step(clamp, input_torque, load_torque)
        w1 = sim.speeds
        if pt.vehicle is not None:
            speed = pt.vehicle.speed(w1[self._body_at])
            acceleration = (speed - self._v_prev) / self.dt
            self.jerk = (acceleration - self.acceleration) / self.dt if self._accelerated else 0.0
            self._accelerated = True
            self.acceleration, self._v_prev = acceleration, speed
        if self._sensor_at:
            before, t, dt = self._sensed, sim.t, self.dt
            read = False
            for sensor, at in self._sensor_at:
                read = sensor.advance(t, before[at], w1[at], dt) or read
            self._sensed, self.sensors_read = w1, read
        if self.thermal is not None:
            self._advance_temperatures(w[self._engine_at])

    # ---- temperatures -------------------------------------------------------------------
    def set_capacity_factor(self, i, factor):
        """Element `i`'s friction x `factor` by a fault (``capacity_loss``; 1.0: healthy), on
        top of what its plates' temperature makes of it."""
        self._fault_capacity[i] = float(factor)
        self._set_capacity(i)

    def _set_capacity(self, i):
        factor = self._fault_capacity[i] * self._thermal_capacity[i]
        if factor != self.sim.capacity_factor(i):
            self.sim.set_capacity_factor(i, factor)

    def _advance_temperatures(self, pump_speed):
        """The step's losses into the thermal network, then its effects for the next step."""
        th, heat = self.thermal, self._heat
        self.sim.accumulate_losses(self._loss_spec, self._drag, 0.5 * self.dt, heat)
        self._since += 1
        if self._since < self._every:
            return
        dt = self._since * self.dt
        th.take_heat(heat, dt, pump_speed)
        self._since = 0
        self._apply_temperatures()
        if self.atf_sensor is not None:
            self.atf_sensor.advance(th.atf_temperature, dt)

    def _apply_temperatures(self):
        """Friction, fill, lag and drag from the temperatures, each where its temperature has
        moved :data:`APPLY_STEP_K` from where it was last set (or at the start)."""
        th, sim = self.thermal, self.sim
        applied = self._applied
        if applied is None:
            applied = self._applied = [None, [None] * len(th.index)]
        plates, table = applied[1], th.data.friction_factor
        for k, (i, temperature) in enumerate(zip(th.index, th.plate_temperatures)):
            if plates[k] is not None and abs(temperature - plates[k]) < APPLY_STEP_K:
                continue
            plates[k] = temperature
            factor = table(temperature)
            if factor != self._thermal_capacity[i]:
                self._thermal_capacity[i] = factor
                self._set_capacity(i)
        if applied[0] is not None and abs(th.atf_temperature - applied[0]) < APPLY_STEP_K:
            return
        applied[0] = th.atf_temperature
        oil = th.hydraulic_factors()
        if oil != self._oil:
            self._oil = oil
            if len(self.actuators):
                self.actuators.set_oil_factors(*oil)
        drag = th.drag_coefficient()
        if drag != self._drag:
            self._drag = drag
            sim.set_drag(th.index, drag)

    # ---- the driveline ------------------------------------------------------------------
    def driveline_outputs(self):
        """(vehicle_jerk [m/s^3], half_shaft_torque [N*m] at the wheels, wheel_speed [rad/s],
        tyre_slip): the jerk with a vehicle, the wheel speed with a vehicle (the output's over
        the final drive where the car is rigid on it), torque and slip with a driveline; NaN
        where the plant has no such part."""
        pt, nan = self.powertrain, float("nan")
        v = pt.vehicle
        if v is None:
            return nan, nan, nan, nan
        w = self.sim.speeds
        wheel = w[self._wheels_at] / v.final_drive
        if pt.tyre is None:
            return self.jerk, nan, wheel, nan
        shafts = self.sim.compliance_torques[0]
        tread = self.sim.compliance_states[-1]
        return self.jerk, shafts * self._shaft_factor, wheel, pt.tyre.slip(tread)

    @property
    def atf_temperature(self):
        """[degC] of the ATF sump, NaN without a thermal section."""
        return self.thermal.atf_temperature if self.thermal is not None else float("nan")

    @property
    def clutch_temperatures(self):
        """[degC] of each element's plates (NaN where it has no plate model)."""
        out = [float("nan")] * self.powertrain.gearbox.n_clutches
        if self.thermal is not None:
            for i, t in zip(self.thermal.index, self.thermal.plate_temperatures):
                out[i] = t
        return out

    def _clamp(self, setpoints, advance):
        """The pressures the model sees [Pa]: clamp pressures of the actuated elements, the
        setpoints of the others, the brake's from the brake input."""
        out = list(setpoints)
        if advance:
            self.actuators.advance(setpoints, out)
        else:
            for i, p in zip(self.actuators.index, self.actuators.clamp_pressures()):
                out[i] = p
        if self.faults.valves:   # faulty valves of elements without hydraulics
            self.faults.valve_pressures(out)
        if self.brake_index is not None:
            out[self.brake_index] = self.brake * BRAKE_PRESSURE
        return out

    # ---- outputs ------------------------------------------------------------------------
    @property
    def pressures(self):
        """Actual pressure of each element [Pa]: the piston's where it has hydraulics, else the
        setpoint (the brake's: its equivalent pressure)."""
        return self._actual(list(self.sim.pressures))

    def _actual(self, pressures):
        """`pressures` [Pa] with each actuated element's piston pressure put in (in place)."""
        for i, p in zip(self.actuators.index, self.actuators.pressures):
            pressures[i] = p
        return pressures

    @property
    def fill(self):
        """Fill fraction 0..1 of each element (1 for elements without hydraulics)."""
        out = [1.0] * self.powertrain.gearbox.n_clutches
        for i, fill in zip(self.actuators.index, self.actuators.fills):
            out[i] = fill
        return out

    @property
    def engine_speed(self):
        """[rad/s]"""
        return self.sim.speeds[self.powertrain.engine_index]

    @property
    def turbine_speed(self):
        """[rad/s] the gearbox input"""
        return self.sim.speeds[self.powertrain.turbine_index]

    @property
    def vehicle_speed(self):
        """[m/s], NaN without a vehicle"""
        v = self.powertrain.vehicle
        if v is None:
            return float("nan")
        return v.speed(self.sim.speeds[self._body_at])

    def outputs(self):
        """What a state message carries, at once (a real-time publisher's read per tick).

        Returns
        -------
        dict
            ``speeds, slips, torques, capacities, pressures`` (actual), ``locked,
            shaft_torque, input_torque, load_torque, gear`` as
            :meth:`GearboxSimulator.outputs <pgbox_sim.model.simulator.GearboxSimulator.outputs>`,
            and ``setpoints, fill, engine_speed`` (NaN without an engine), ``turbine_speed``,
            ``vehicle_speed, acceleration`` (NaN without a vehicle), ``atf_temperature,
            clutch_temperatures`` [degC] (NaN without a thermal section, or per element
            without a plate model), and :data:`DRIVELINE_OUTPUTS` as
            :meth:`driveline_outputs` gives them.
        """
        (speeds, slips, torques, caps, pressures, locked, shaft, t_in, t_load,
         gear) = self.sim.outputs()
        pt = self.powertrain
        nan = float("nan")
        v = pt.vehicle
        return {"speeds": speeds, "slips": slips, "torques": torques, "capacities": caps,
                "pressures": self._actual(pressures), "locked": locked, "shaft_torque": shaft,
                "input_torque": t_in, "load_torque": t_load, "gear": gear,
                "setpoints": list(self.setpoints), "fill": self.fill,
                "engine_speed": speeds[pt.engine_index] if pt.engine is not None else nan,
                "turbine_speed": speeds[pt.turbine_index],
                "vehicle_speed": v.speed(speeds[self._body_at]) if v else nan,
                "acceleration": self.acceleration if v else nan,
                "atf_temperature": self.atf_temperature,
                "clutch_temperatures": self.clutch_temperatures,
                **dict(zip(DRIVELINE_OUTPUTS, self.driveline_outputs()))}

    def output_writer(self, offsets, copies=(), no_gear=-128):
        """:meth:`GearboxSimulator.output_writer
        <pgbox_sim.model.simulator.GearboxSimulator.output_writer>` with the powertrain's
        outputs as :meth:`outputs` gives them: ``pressures`` actual, and the fields of
        :data:`POWERTRAIN_OUTPUTS` (the speeds among them read from ``speeds``, which must then
        be written too). What this powertrain keeps constant (NaN without an engine, a
        vehicle or a thermal section) is not written: the buffer holds a whole state written
        once before (a message packed from :meth:`outputs`). Without parts this is one
        compiled call, the setpoints and turbine speed copied in it; with parts, two (the
        plant's own doubles gathered by :func:`step_kernel.doubles_into`) where the kernel is
        built.

        Parameters
        ----------
        offsets : dict
            Byte offset of each field to write, by name.
        copies : sequence of (int, int, int)
            ``(destination, source, bytes)`` copied within the buffer after the gearbox's
            fields are written.
        no_gear : int
            The ``gear`` written when the locked set matches no gear.

        Returns
        -------
        callable
            ``write(buf, t=0.0)`` into the writable buffer `buf`, the stamp of time `t` [s].
        """
        unknown = sorted(set(offsets) - set(OUTPUT_FIELDS) - set(POWERTRAIN_OUTPUTS))
        if unknown:
            raise ValueError(f"output_writer: {unknown} are not outputs of the powertrain")
        speeds_at = offsets.get("speeds")
        derived = {"engine_speed", "turbine_speed", "vehicle_speed"} & set(offsets)
        if derived and speeds_at is None:
            raise ValueError(f"output_writer: {sorted(derived)} are read from speeds: give "
                             f"its offset too")
        pt, nc = self.powertrain, self.powertrain.gearbox.n_clutches
        box = {k: v for k, v in offsets.items() if k in OUTPUT_FIELDS}
        # speeds that repeat a member's: copied within the buffer
        moves = [(offsets[name], speeds_at + 8 * index, 8) for name, index in (
            ("engine_speed", pt.engine_index), ("turbine_speed", pt.turbine_index))
            if name in offsets and (name != "engine_speed" or self.engine is not None)]
        bare = not self._parts   # the gearbox alone: its setpoints are its pressures
        if bare and "setpoints" in offsets and "pressures" in offsets:
            moves.append((offsets["setpoints"], offsets["pressures"], 8 * nc))
        write_box = self.sim.output_writer(box, list(copies) + moves, no_gear)
        if bare:
            return write_box
        pressures_at = offsets.get("pressures")
        thermal, vehicle = self.thermal, pt.vehicle
        plates_at = offsets.get("clutch_temperatures")
        # where each of the plant's doubles goes (None, []: not written), for either writer
        where = dict(
            speeds=speeds_at,
            actuated=[pressures_at + 8 * i for i in self.actuators.index]
            if pressures_at is not None else [],
            setpoints=offsets.get("setpoints"),
            fill=offsets.get("fill") if len(self.actuators) else None,
            vehicle=offsets.get("vehicle_speed") if vehicle is not None else None,
            output=speeds_at + 8 * self._body_at if speeds_at is not None else None,
            acceleration=offsets.get("acceleration") if vehicle is not None else None,
            atf=offsets.get("atf_temperature") if thermal is not None else None,
            plates=[plates_at + 8 * i for i in thermal.index]
            if thermal is not None and plates_at is not None else [],
            # the driveline's (constant NaN without a vehicle: not written)
            feel=[offsets.get(name) for name in DRIVELINE_OUTPUTS] if vehicle is not None
            else [])
        if step_kernel.doubles_into is not None:
            return self._compiled_writer(write_box, where)
        return self._python_writer(write_box, where)

    def _python_writer(self, write_box, where):
        """:meth:`output_writer`'s ``write`` without the kernel: `write_box` (the gearbox's
        fields), then the plant's doubles packed at the byte offsets `where` names, each run
        of consecutive doubles by one pack."""
        per_element = struct.Struct(f"<{self.powertrain.gearbox.n_clutches}d")
        vehicle, thermal = self.powertrain.vehicle, self.thermal
        setpoints_at, fill_at, vehicle_at, output_at, acceleration_at, atf_at = (
            where[k] for k in ("setpoints", "fill", "vehicle", "output", "acceleration", "atf"))
        actuated, plates_at, feel_at = (_runs(where[k]) for k in ("actuated", "plates", "feel"))

        def write(buf, t=0.0):
            write_box(buf, t)
            if actuated:
                pressures = self.actuators.pressures
                for run, at, a, b in actuated:
                    run.pack_into(buf, at, *pressures[a:b])
            if setpoints_at is not None:
                per_element.pack_into(buf, setpoints_at, *self.setpoints)
            if fill_at is not None:
                per_element.pack_into(buf, fill_at, *self.fill)
            if vehicle_at is not None:
                _F64.pack_into(buf, vehicle_at,
                               vehicle.speed(_F64.unpack_from(buf, output_at)[0]))
            if acceleration_at is not None:
                _F64.pack_into(buf, acceleration_at, self.acceleration)
            if atf_at is not None:
                _F64.pack_into(buf, atf_at, thermal.atf_temperature)
            if plates_at:
                temperatures = thermal.plate_temperatures
                for run, at, a, b in plates_at:
                    run.pack_into(buf, at, *temperatures[a:b])
            if feel_at:
                feel = self.driveline_outputs()
                for run, at, a, b in feel_at:
                    run.pack_into(buf, at, *feel[a:b])
        return write

    def _compiled_writer(self, write_box, where):
        """:meth:`output_writer`'s ``write`` as one call of :func:`step_kernel.doubles_into`
        after `write_box` (the gearbox's fields): a plan of where each of the plant's doubles
        comes from and goes (the byte offsets `where` names), made here, and the values it
        reads handed over each call. The vehicle's and the wheels' speeds are the output's
        and the wheels' member speeds just written, over the same factors as
        :meth:`VehicleData.speed <pgbox_sim.model.vehicle.VehicleData.speed>` and
        :meth:`driveline_outputs` (a factor of 1 changes no bit)."""
        nc, pt = self.powertrain.gearbox.n_clutches, self.powertrain
        vehicle, thermal = pt.vehicle, self.thermal
        # the sources handed over each call, by their place in its tuple
        # (the buffer itself: -1)
        nan_, one, act, setpoints, plates, acceleration, atf, jerk, feel, written = \
            0, 1, 2, 3, 4, 5, 6, 7, 8, -1
        rows = []

        def put(source, element, at, a=1.0, b=1.0, c=1.0):
            rows.append((source, element, at, a, b, c))

        for j, at in enumerate(where["actuated"]):   # the pistons' pressures: state[4 j + 1]
            put(act, 4 * j + 1, at)
        if where["setpoints"] is not None:
            for i in range(nc):
                put(setpoints, i, where["setpoints"] + 8 * i)
        if where["fill"] is not None:
            filled = dict(zip(self.actuators.index, range(len(self.actuators))))
            for i in range(nc):   # a piston's fill: state[4 j]; 1 without hydraulics
                if i in filled:
                    put(act, 4 * filled[i], where["fill"] + 8 * i)
                else:
                    put(one, 0, where["fill"] + 8 * i)
        if where["vehicle"] is not None:
            put(written, where["output"], where["vehicle"], vehicle.wheel_radius,
                vehicle.final_drive)
        if where["acceleration"] is not None:
            put(acceleration, 0, where["acceleration"])
        if where["atf"] is not None:
            put(atf, 0, where["atf"])
        for k, at in enumerate(where["plates"]):
            put(plates, k, at)
        # the driveline's: worked out in Python with a tyre (or without the speeds written)
        speeds_at, feel_at = where["speeds"], where["feel"]
        by_python = pt.tyre is not None or speeds_at is None
        for k, at in enumerate(feel_at):
            if at is None:
                continue
            if by_python:
                put(feel, k, at)
            elif DRIVELINE_OUTPUTS[k] == "vehicle_jerk":
                put(jerk, 0, at)
            elif DRIVELINE_OUTPUTS[k] == "wheel_speed":
                put(written, speeds_at + 8 * self._wheels_at, at, 1.0, vehicle.final_drive)
            else:   # the tyre's: none
                put(nan_, 0, at)
        plan = np.array(rows, dtype=float).reshape(-1)
        gather, nan, no_feel = step_kernel.doubles_into, math.nan, ()

        def write(buf, t=0.0):
            write_box(buf, t)
            gather(buf, plan, (
                nan, 1.0, self.actuators.state, self.setpoints,
                thermal.plate_temperatures if thermal is not None else no_feel,
                self.acceleration, thermal.atf_temperature if thermal is not None else nan,
                self.jerk, self.driveline_outputs() if by_python and feel_at else no_feel))
        return write

    # read every tick: properties, not the delegation below (a failed lookup first)
    t = property(attrgetter("sim.t"), doc="Simulated time [s].")
    speeds = property(attrgetter("sim.speeds"), doc="Inertia speeds [rad/s] (the model's).")
    slips = property(attrgetter("sim.slips"), doc="Element slips [rad/s] (the model's).")
    locked = property(attrgetter("sim.locked"), doc="Each element locked (the model's).")
    gear = property(attrgetter("sim.gear"), doc="The gear of the locked set (the model's).")
    input_torque = property(attrgetter("sim.input_torque"),
                            doc="Input torque acting now [N*m] (the model's).")

    def __getattr__(self, name):
        # everything else (torques, events, mode, ...) is the model's
        return getattr(self.__dict__["sim"], name)
