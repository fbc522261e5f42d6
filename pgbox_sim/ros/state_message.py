"""``pgbox_msgs/GearboxState`` from the simulator: what ``gearbox_sim`` publishes each tick."""
from pgbox_msgs.msg import GearboxState, SpeedSensors

from .stamps import set_stamp


class StateMessages:
    """Fills a ``GearboxState`` from a :class:`~pgbox_sim.model.simulator.GearboxSimulator`.

    The names (frame id = the gearbox's name, inertia and clutch names) are made once; the
    arrays follow the gearbox file.
    """

    def __init__(self, gearbox):
        self.frame_id = gearbox.name
        self.inertia_name = list(gearbox.inertia_names)
        self.clutch_name = list(gearbox.clutch_names)
        self._nan = float("nan")

    def fill(self, sim, t):
        """The state of `sim` stamped at `t` [s] (simulated time plus any clock offset)."""
        msg = GearboxState()
        set_stamp(msg.header, t)
        msg.header.frame_id = self.frame_id
        msg.inertia_name = self.inertia_name
        msg.clutch_name = self.clutch_name
        msg.speed = sim.speeds
        msg.clutch_slip = sim.slips
        msg.clutch_torque = sim.torques
        msg.clutch_capacity = sim.capacities
        msg.clutch_pressure = sim.pressures        # actual (the piston's where hydraulics)
        msg.clutch_locked = sim.locked
        msg.shaft_torque = sim.shaft_torque
        msg.input_torque = sim.input_torque
        msg.load_torque = sim.load_torque
        gear = sim.gear
        msg.gear = GearboxState.GEAR_NONE if gear is None else gear
        pt = sim.powertrain
        msg.clutch_pressure_command = list(sim.setpoints)
        msg.clutch_fill = sim.fill
        msg.turbine_speed = sim.turbine_speed
        msg.engine_speed = sim.engine_speed if pt.engine is not None else self._nan
        msg.engine_torque = msg.input_torque
        if pt.vehicle is not None:
            msg.vehicle_speed, msg.vehicle_acceleration = sim.vehicle_speed, sim.acceleration
        else:
            msg.vehicle_speed = msg.vehicle_acceleration = self._nan
        return msg

    def sensors(self, sim, t):
        """A ``SpeedSensors`` message when a sensor took a reading in the last step, else None."""
        new = [s for s in sim.sensors.values() if abs(s.t_reading - sim.t) < 1e-12]
        if not new:
            return None
        msg = SpeedSensors()
        set_stamp(msg.header, t)
        msg.engine_speed, msg.turbine_speed, msg.output_speed = (
            sim.sensors[n].reading if n in sim.sensors else self._nan
            for n in ("engine", "turbine", "output"))
        return msg
