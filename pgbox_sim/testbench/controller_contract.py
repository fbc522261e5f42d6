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

from ..node.commands import PressureCommands

INF = math.inf


class ContractError(RuntimeError):
    """A controller class that does not keep the offline contract; the message says what it
    returned or lacks, and what was expected."""


def commanded_elements(gearbox):
    """The names of the elements a controller commands, in the gearbox's order: its friction
    elements without the one-way clutches and without the service brake (gearbox_sim's
    :attr:`~pgbox_sim.node.commands.PressureCommands.commanded`)."""
    return PressureCommands.for_gearbox(gearbox).commanded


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
    pressures in force where it is delivered), or None.

    A reply that is no command at all (a text, a number) breaks the contract
    (:class:`ContractError`: the case's error). A command gearbox_sim would refuse (an element
    the controller does not command, a count that does not match, a pressure that is not
    finite or below 0) raises gearbox_sim's own :class:`~pgbox_sim.node.commands.CommandError`
    with its words: the runner refuses it as the node does, keeps the pressures in force and
    counts it for the case's built-in ``{never: command_rejected}``."""

    def __init__(self, gearbox, where):
        self.where = where
        self.commands = PressureCommands.for_gearbox(gearbox)   # gearbox_sim's checks
        self.names = self.commands.commanded
        self.index = {n: gearbox.clutch_index(n) for n in self.names}
        self.clutch_names = self.commands.clutch_names
        self.n = gearbox.n_clutches
        self._zeros = [0.0] * self.n

    def expected(self):
        """What a reply may be, in words."""
        return (f"a mapping of element names ({', '.join(self.names)}) to pressures [Pa], a "
                f"sequence of {len(self.names)} pressures in that order, or None")

    def _refuse(self, reply, t, why):
        text = repr(reply)
        text = text if len(text) <= 120 else text[:117] + "..."
        raise ContractError(f"{self.where}: on_state returned {text} at t = {t:.3f} s ({why}); "
                            f"expected {self.expected()}")

    def _checked(self, names, values):
        """The full pressure list of a command as gearbox_sim reads it, or CommandError."""
        return self.commands.apply(names, values, self._zeros)

    def read(self, reply, t):
        """The plant's form of `reply`, the answer to the state at `t` [s].

        Raises
        ------
        ContractError
            If `reply` is no command (not a mapping, a sequence or None).
        CommandError
            If gearbox_sim would refuse it (its words, naming the field and the value).
        """
        if reply is None:
            return None
        if type(reply) is list and len(reply) == self.n:   # the example controller's form
            total = sum(reply)   # NaN or infinite where a value is; then checked one by one
            if total == total and total != INF and min(reply) >= 0.0:
                return reply
            for name, v in zip(self.clutch_names, reply):
                if not isinstance(v, Real) or not math.isfinite(v) or v < 0.0:
                    self._checked([name], [v])   # raises gearbox_sim's words
            return list(reply)
        if isinstance(reply, dict):
            for v in reply.values():
                if isinstance(v, bool) or not isinstance(v, Real):
                    self._refuse(reply, t, f"{v!r} is not a number")
            names = [str(k) for k in reply]
            self._checked(names, list(reply.values()))
            return {self.index[k]: float(v) for k, v in zip(names, reply.values())}
        if isinstance(reply, (str, bytes)) or not hasattr(reply, "__len__"):
            self._refuse(reply, t, f"a {type(reply).__name__}")
        values = list(reply)
        for v in values:
            if isinstance(v, bool) or not isinstance(v, Real):
                self._refuse(reply, t, f"{v!r} is not a number")
        if len(values) == self.n:   # every element of the gearbox, in its order
            for name, v in zip(self.clutch_names, values):
                if not math.isfinite(v) or v < 0.0:
                    self._checked([name], [v])
            return values
        return self._checked([], values)   # the commanded ones in order, or refused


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
