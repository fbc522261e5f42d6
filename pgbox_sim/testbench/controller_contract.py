"""The contract of a controller class the test bench runs offline (``controller: {python:
module:Class}``), checked where the class is built and at every reply, so that a mismatch is an
error naming what came and what was expected, never a trace from inside the model.

A class is built as ``Class(gearbox, params)`` and must have ``request(gear)`` and
``on_state(t, gear, input_speed, output_speed, slips, locked, **plant)``. ``on_state``
returns the pressure setpoints [Pa] of the elements it commands (:func:`commanded_elements`:
the gearbox's friction elements without the one-way clutches and without the vehicle's
service brake ``BRAKE``, which is the driver's) as

- a mapping by element name, ``{"A": 1.2e6, "TCC": 0.0}``: the elements named change, the
  others keep what they had (as a ``ClutchPressures`` message naming a subset);
- a sequence in the order of :func:`commanded_elements` (or one value for every element of
  the gearbox, ``gearbox.clutch_names``' order, the form the example controller returns; the
  brake's and one-way clutches' entries are then ignored);
- None: keep the last pressures.
"""
import math
from numbers import Real

#: The vehicle's service brake, an element of a car's gearbox that no controller commands.
SERVICE_BRAKE = "BRAKE"


class ContractError(RuntimeError):
    """A controller class that does not keep the offline contract; the message says what it
    returned or lacks, and what was expected."""


def commanded_elements(gearbox):
    """The names of the elements a controller commands, in the gearbox's order: its friction
    elements without the one-way clutches and without the service brake."""
    free = gearbox.free_direction
    return tuple(c for i, c in enumerate(gearbox.clutch_names)
                 if c != SERVICE_BRAKE and not free[i])


def check_class(ctl, where):
    """Raise :class:`ContractError` where the controller object `ctl` lacks a method of the
    contract."""
    for name in ("request", "on_state"):
        if not callable(getattr(ctl, name, None)):
            raise ContractError(f"{where}: {type(ctl).__name__} has no method {name}() "
                                f"(the offline contract: request(gear), on_state(t, gear, "
                                f"input_speed, output_speed, slips, locked, **plant); "
                                f"docs/testing.md)")


class PressureReply:
    """Reads what ``on_state`` returned into what the plant takes: a list of one pressure per
    element of the gearbox, or ``{element index: pressure}`` for a mapping (merged into the
    pressures in force where it is delivered), or None. The first reply of each form is checked
    value by value; later ones by their form and length."""

    def __init__(self, gearbox, where):
        self.where = where
        self.names = commanded_elements(gearbox)
        self.index = {n: gearbox.clutch_index(n) for n in self.names}
        self.n = gearbox.n_clutches
        self._checked = set()

    def expected(self):
        """What a reply may be, in words."""
        return (f"a mapping of element names ({', '.join(self.names)}) to pressures [Pa], a "
                f"sequence of {len(self.names)} pressures in that order, or None")

    def _refuse(self, reply, t, why):
        text = repr(reply)
        text = text if len(text) <= 120 else text[:117] + "..."
        raise ContractError(f"{self.where}: on_state returned {text} at t = {t:.3f} s ({why}); "
                            f"expected {self.expected()}")

    def _values(self, reply, values, t):
        for v in values:
            if isinstance(v, bool) or not isinstance(v, Real) or not math.isfinite(v) or v < 0.0:
                self._refuse(reply, t, f"{v!r} is not a pressure >= 0 [Pa]")

    def read(self, reply, t):
        """The plant's form of `reply`, the answer to the state at `t` [s].

        Raises
        ------
        ContractError
            If `reply` is none of the forms of the contract.
        """
        if reply is None:
            return None
        kind = type(reply)
        if kind is list and len(reply) == self.n and kind in self._checked:
            return reply   # the example controller's form, checked at its first state
        if isinstance(reply, dict):
            unknown = [k for k in reply if k not in self.index]
            if unknown:
                self._refuse(reply, t, f"{unknown[0]!r} is not an element it commands")
            if dict not in self._checked:
                self._values(reply, reply.values(), t)
                self._checked.add(dict)
            return {self.index[k]: float(v) for k, v in reply.items()}
        if isinstance(reply, (str, bytes)):
            self._refuse(reply, t, f"a {kind.__name__}")
        try:
            length = len(reply)
        except TypeError:
            self._refuse(reply, t, f"a {kind.__name__}")
        if length == self.n:
            if kind not in self._checked:
                self._values(reply, reply, t)
                self._checked.add(kind)
            return list(reply)
        if length == len(self.names):
            if ("short", kind) not in self._checked:
                self._values(reply, reply, t)
                self._checked.add(("short", kind))
            full = [0.0] * self.n
            for name, v in zip(self.names, reply):
                full[self.index[name]] = v
            return full
        self._refuse(reply, t, f"{length} values")
        return None   # (not reached)


def event_fields(ev, where):
    """(t, kind, from_gear, to_gear, message, request_time, level, code) of an event a
    controller handed to ``on_event``: any object with the fields ``t`` [s], ``kind``,
    ``from_gear``, ``to_gear``, ``message``, and optionally ``request_time`` [s] (an accepted
    request's), ``level`` and ``code`` (a ``fault``'s), as
    :class:`~pgbox_sim.control.shift_control.ShiftEvent` has them.

    Raises
    ------
    ContractError
        If one of the required fields is missing.
    """
    missing = [f for f in ("t", "kind", "from_gear", "to_gear", "message") if not hasattr(ev, f)]
    if missing:
        raise ContractError(f"{where}: on_event was given {ev!r}, which lacks {missing[0]} "
                            f"(an event has t, kind, from_gear, to_gear, message, and "
                            f"optionally request_time, level, code: ShiftEvent's fields)")
    return (ev.t, ev.kind, ev.from_gear, ev.to_gear, ev.message,
            getattr(ev, "request_time", None), getattr(ev, "level", "") or "",
            getattr(ev, "code", "") or "")
