"""The early stop of a lockstep ``~/step`` call (``Step.srv``'s ``stop_every``, ``stop_when``,
``stop_values``): the call ends after the first of its ticks, every ``stop_every`` from its
start, whose state meets the scripts' step conditions named
(:data:`~pgbox_sim.control.demo_script.CONDITIONS`, read as :meth:`Step.ready` reads them).

The values are read from the state as published (its bytes, or the message), so the call
stops at the state at which a client that reads the same states ``stop_every`` ticks at a time
would have found the conditions met.
"""
import math
import struct

from ..control.demo_script import CONDITIONS, Step


class StepStop:
    """When a ``~/step`` call stops early: at a tick count of the call that is a multiple of
    `every`, at a state meeting `step`'s conditions (a
    :class:`~pgbox_sim.control.demo_script.Step` with conditions only)."""

    def __init__(self, every, step):
        self.every, self.step = int(every), step

    def due(self, ticks):
        """Whether the call's tick number `ticks` (from 1) is one the conditions are read at."""
        return ticks % self.every == 0

    def holds(self, values):
        """Whether the conditions hold for `values`: ``(input speed [rad/s], output speed
        [rad/s], vehicle speed [m/s] or None, gear or None)``."""
        return self.step.ready(*values)


def step_stop(request):
    """The :class:`StepStop` a ``~/step`` request asks for, or None (``stop_every`` 0).

    Raises
    ------
    ValueError
        Naming the field and the value: an unknown condition, a count of values that does
        not match the names, a value that is not finite.
    """
    every, names, values = int(request.stop_every), list(request.stop_when), \
        [float(v) for v in request.stop_values]
    if every == 0:
        if names or values:
            raise ValueError(f"stop_when: {names} given with stop_every: 0 (never stop "
                             f"early); give stop_every > 0")
        return None
    if len(names) != len(values):
        raise ValueError(f"stop_values: {len(values)} values for {len(names)} stop_when "
                         f"names; give one value per name")
    if not names:
        raise ValueError(f"stop_when: empty with stop_every: {every}; name a condition "
                         f"({', '.join(CONDITIONS)})")
    for name, value in zip(names, values):
        if name not in CONDITIONS:
            raise ValueError(f"stop_when: {name!r} is not a step condition (one of "
                             f"{', '.join(CONDITIONS)})")
        if not math.isfinite(value):
            raise ValueError(f"stop_values: {name}: {value} is not a finite number")
    return StepStop(every, Step(**dict(zip(names, values))))


def condition_reader(layout, input_index, output_index, has_vehicle, gear_none):
    """A function of a published state (its CDR bytes, laid out by `layout`, a
    :class:`~pgbox_sim.ros.state_wire.CdrLayout` of ``GearboxState``, or the message) that
    gives what the conditions read: ``(input speed, output speed, vehicle speed or None (no
    vehicle), gear or None (`gear_none`))``."""
    at = layout.offsets
    speed = struct.Struct("<d")
    w_in, w_out = at["speed"] + 8 * input_index, at["speed"] + 8 * output_index
    v_at, gear_at = at["vehicle_speed"], at["gear"]

    def read(state):
        if isinstance(state, (bytes, bytearray)):
            w, v = speed.unpack_from(state, w_in)[0], speed.unpack_from(state, v_at)[0]
            out = speed.unpack_from(state, w_out)[0]
            gear = struct.unpack_from("<b", state, gear_at)[0]
        else:
            w, out, v = state.speed[input_index], state.speed[output_index], \
                state.vehicle_speed
            gear = state.gear
        return (w, out, v if has_vehicle else None, None if gear == gear_none else int(gear))
    return read
