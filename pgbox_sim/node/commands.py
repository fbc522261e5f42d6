"""Commands from the outside (ROS messages or any other source), checked before they reach
the model. No ROS import: the node hands each message's fields here.

A rejected command raises :class:`CommandError` naming the field and the value; the caller keeps
the last valid command, counts the rejection and keeps running.
"""
import math

from ..model.vehicle import BRAKE


class CommandError(ValueError):
    """A command that is rejected; ``kind`` is a short key for the diagnostics counters."""

    def __init__(self, kind, message):
        super().__init__(message)
        self.kind = kind


def clutch_pressures(clutch_names, names, pressures, current, one_way=(), not_commanded=None):
    """Apply a pressure command to `current` and return the new pressure list [Pa].

    Parameters
    ----------
    clutch_names : sequence of str
        The gearbox's clutch names (config order).
    names : sequence of str
        Clutches named by the command; empty means every friction element in config order
        (every clutch but the one-way clutches).
    pressures : sequence of float
        Commanded pressures [Pa], one per name (or per clutch when `names` is empty).
    current : sequence of float
        Pressures in force now [Pa]; clutches the command does not name keep these.
    one_way : collection of str
        Names of the one-way clutches: they take no pressure, and a command naming one is
        refused.
    not_commanded : dict, optional
        ``{name: reason}`` of further elements that take no pressure command (the service
        brake, commanded as the driver's brake).

    Raises
    ------
    CommandError
        On a length mismatch, an unknown or repeated clutch, a one-way clutch, or a pressure
        that is not finite or is negative. Nothing is applied then.
    """
    names, pressures = list(names), list(pressures)
    if not names:
        not_commanded = not_commanded or {}
        commanded = [c for c in clutch_names if c not in one_way and c not in not_commanded]
        if len(pressures) != len(commanded):
            raise CommandError("length", f"clutch_pressures.pressure: {len(pressures)} values "
                                         f"with an empty name list, expected {len(commanded)} "
                                         f"(one per friction element: {', '.join(commanded)})")
        names = commanded
    elif len(names) != len(pressures):
        raise CommandError("length", f"clutch_pressures: {len(names)} names but "
                                     f"{len(pressures)} pressures")
    new = list(current)
    seen = set()
    for name, p in zip(names, pressures):
        if name not in clutch_names:
            raise CommandError("unknown_clutch", f"clutch_pressures.name: unknown clutch "
                                                 f"{name!r} (known: {', '.join(clutch_names)})")
        if name in one_way:
            raise CommandError("one_way_clutch", f"clutch_pressures.name: {name!r} is a one-way "
                                                 "clutch: it takes no pressure (it locks and "
                                                 "frees by itself)")
        if not_commanded and name in not_commanded:
            raise CommandError("not_commanded", f"clutch_pressures.name: {name!r} "
                                                f"{not_commanded[name]}")
        if name in seen:
            raise CommandError("repeated_clutch", f"clutch_pressures.name: {name!r} given twice")
        seen.add(name)
        if not math.isfinite(p):
            raise CommandError("non_finite", f"clutch_pressures.pressure[{name}]: {p!r} is not "
                                             "finite")
        if p < 0.0:
            raise CommandError("negative_pressure", f"clutch_pressures.pressure[{name}]: {p!r} "
                                                    "Pa is negative")
        new[clutch_names.index(name)] = float(p)
    return new


class PressureCommands:
    """:func:`clutch_pressures` for one gearbox, each list of names checked once.

    A controller names the same elements in every command; their positions are kept for the
    name lists that passed once (at most :attr:`KEPT` of them), and a command with one of
    them has only its pressures checked. Anything else, and any pressure that is not finite
    and >= 0, goes through :func:`clutch_pressures` itself: the same result, the same first
    error.
    """

    KEPT = 64

    def __init__(self, clutch_names, one_way=(), not_commanded=None):
        self.clutch_names, self.one_way = list(clutch_names), frozenset(one_way)
        self.not_commanded = dict(not_commanded or {})
        self._positions = {}   # tuple of names -> the elements' indices

    @classmethod
    def for_gearbox(cls, gearbox):
        """The checks of `gearbox`'s pressure commands: its one-way clutches take none, and
        neither does a car's service brake (``BRAKE``, the driver's: ``driver_input.brake``)."""
        names = list(gearbox.clutch_names)
        return cls(names, (names[i] for i in gearbox.one_way),
                   {BRAKE: "is the service brake: command it on driver_input.brake"}
                   if BRAKE in names else {})

    @property
    def commanded(self):
        """The elements a command with no names sets, in the gearbox's order: every one but
        the one-way clutches and those not commanded."""
        return tuple(c for c in self.clutch_names
                     if c not in self.one_way and c not in self.not_commanded)

    def apply(self, names, pressures, current):
        """The new pressure list [Pa] (see :func:`clutch_pressures`)."""
        key = tuple(names)
        at = self._positions.get(key)
        if at is not None and len(pressures) == len(at):
            new = list(current)
            for i, p in zip(at, pressures):
                if not 0.0 <= p < math.inf:   # NaN, infinite or negative: named below
                    break
                new[i] = float(p)
            else:
                return new
        new = clutch_pressures(self.clutch_names, names, pressures, current, self.one_way,
                               self.not_commanded)
        if at is None and len(self._positions) < self.KEPT:   # the names passed
            named = key or self.commanded
            self._positions[key] = [self.clutch_names.index(n) for n in named]
        return new


def torque(field, value):
    """Check a torque command [N*m]; return it as float or raise :class:`CommandError`."""
    if not math.isfinite(value):
        raise CommandError("non_finite", f"{field}.torque: {value!r} is not finite")
    return float(value)


def fraction(field, value):
    """Check a 0..1 input (pedal, brake); return it as float or raise :class:`CommandError`."""
    if not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise CommandError("out_of_range", f"{field}: {value!r} is not in 0..1")
    return float(value)


def grade(value):
    """Check a road grade (rise over run, |grade| <= 1)."""
    if not math.isfinite(value) or abs(value) > 1.0:
        raise CommandError("out_of_range", f"road_grade.grade: {value!r} is not a grade "
                                           "(rise over run, between -1 and 1)")
    return float(value)


def torque_reduction(value):
    """Check a torque-reduction request [N*m] (finite, >= 0)."""
    if not math.isfinite(value) or value < 0.0:
        raise CommandError("out_of_range", f"torque_reduction.torque: {value!r} N*m is not a "
                                           "reduction (finite, >= 0)")
    return float(value)


class CommandTally:
    """Commands of one topic taken by the node, and those the middleware dropped before it
    took them (a queue overrun under a flood), from the gaps in the publisher's sequence
    numbers.

    Exact for one publisher per topic (the controller); a publisher that starts again (its
    sequence restarts) is followed from its first message; with several publishers at once
    the gaps of each other's messages count as drops (an over-count, never an under-count).
    """

    __slots__ = ("taken", "dropped", "_last")

    def __init__(self):
        self.taken = self.dropped = 0
        self._last = None

    def take(self, sequence):
        """One command taken; `sequence` is its publication sequence number (None where
        the middleware gives none: drops are then not seen)."""
        self.taken += 1
        if sequence is None:
            return
        last = self._last
        if last is None or sequence <= last:   # the first, or a publisher started again
            self.dropped += sequence - 1
        else:
            self.dropped += sequence - last - 1
        self._last = sequence
