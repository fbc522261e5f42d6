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


class ConditionValues:
    """What the step conditions read of a ``GearboxState`` of one plant: ``(input speed,
    output speed [rad/s], vehicle speed [m/s] or None (no vehicle), gear or None
    (`gear_none`))``, the arguments of :meth:`Step.ready`; the node reads them from the
    state it publishes, the bench from the state it took."""

    def __init__(self, input_index, output_index, has_vehicle, gear_none):
        self.input_index, self.output_index = input_index, output_index
        self.has_vehicle, self.gear_none = has_vehicle, gear_none

    def _values(self, w_in, w_out, vehicle_speed, gear):
        return (w_in, w_out, vehicle_speed if self.has_vehicle else None,
                None if gear == self.gear_none else int(gear))

    def of_message(self, state):
        """The values of the message `state`."""
        w = state.speed
        return self._values(w[self.input_index], w[self.output_index], state.vehicle_speed,
                            state.gear)

    def reader(self, layout):
        """A function of a state, its CDR bytes (laid out by `layout`, a
        :class:`~pgbox_sim.node.state_wire.CdrLayout` of ``GearboxState``) or the message,
        that gives its values."""
        at = layout.offsets
        double, int8 = struct.Struct("<d"), struct.Struct("<b")
        w_in, w_out = at["speed"] + 8 * self.input_index, at["speed"] + 8 * self.output_index
        v_at, gear_at = at["vehicle_speed"], at["gear"]

        def read(state):
            if not isinstance(state, (bytes, bytearray)):
                return self.of_message(state)
            return self._values(double.unpack_from(state, w_in)[0],
                                double.unpack_from(state, w_out)[0],
                                double.unpack_from(state, v_at)[0],
                                int8.unpack_from(state, gear_at)[0])
        return read
