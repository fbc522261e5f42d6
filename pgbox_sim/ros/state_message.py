"""``pgbox_msgs/GearboxState`` from the simulator: what ``gearbox_sim`` publishes each tick."""
from pgbox_msgs.msg import GearboxState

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
        msg.clutch_pressure = sim.pressures
        msg.clutch_locked = sim.locked
        msg.shaft_torque = sim.shaft_torque
        msg.input_torque = sim.input_torque
        msg.load_torque = sim.load_torque
        gear = sim.gear
        msg.gear = GearboxState.GEAR_NONE if gear is None else gear
        return msg
