"""A shift schedule (no ROS): upshift lines over pedal and vehicle speed, downshift lines a
hysteresis below them, as a transmission controller's calibration holds them.

File format (``config/schedules/<box>.yaml``)::

    pedal: [0.0, 0.3, 0.6, 1.0]          # breakpoints of the lines, 0..1
    upshift:                             # vehicle speed [m/s] at which gear n goes to n+1
      1: [2.0, 3.5, 5.5, 8.5]
      2: [4.0, 6.5, 9.5, 14.0]
    downshift_fraction: 0.65             # gear n+1 goes back to n below this x the upshift speed

The speed of a line at a pedal position is interpolated between the breakpoints. A kick-down
is what the lines give when the pedal jumps: the downshift lines rise with the pedal, and the
schedule asks for the lowest gear whose line the car is below (at most ``max_skip`` gears at
once).
"""
import bisect
import math
from dataclasses import dataclass, field

from ..model.config_files import config_path
from ..model.validate import ConfigError, load_yaml_file, mapping, number, sequence

#: Bands kept (gear, pedal): beyond, the pedal is moving all the time and they are made anew.
MAX_BANDS = 256


@dataclass(frozen=True)
class ShiftSchedule:
    """Upshift speeds [m/s] per gear against pedal, and the downshift fraction."""

    pedal: tuple
    upshift: dict            # gear -> tuple of speeds [m/s], one per pedal breakpoint
    downshift_fraction: float
    # (gear, pedal) -> (down, up) [m/s]: the band in which `gear` stays (read every state; the
    # pedal moves seldom)
    _bands: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def top(self):
        """The highest gear the schedule reaches."""
        return max(self.upshift) + 1

    def upshift_speed(self, gear, pedal):
        """[m/s] above which `gear` goes up, at `pedal`."""
        return interpolate(pedal, self.pedal, self.upshift[gear])

    def downshift_speed(self, gear, pedal):
        """[m/s] below which `gear` + 1 comes back to `gear`, at `pedal`."""
        return self.downshift_fraction * self.upshift_speed(gear, pedal)

    def target(self, gear, vehicle_speed, pedal, max_skip=0):
        """The gear the schedule wants from forward gear `gear` at `vehicle_speed` [m/s] and
        `pedal` 0..1; `gear` itself inside the hysteresis band."""
        band = self._bands.get((gear, pedal))
        if band is None:
            if len(self._bands) >= MAX_BANDS:   # a pedal that moves all the time
                self._bands.clear()
            band = self._bands[gear, pedal] = self._band(gear, pedal)
        if band[0] <= vehicle_speed <= band[1]:
            return gear
        want = gear
        limit = max_skip or self.top
        while want < self.top and want in self.upshift and \
                vehicle_speed > self.upshift_speed(want, pedal) and want - gear < limit:
            want += 1
        if want != gear:
            return want
        while want > 1 and (want - 1) in self.upshift and \
                vehicle_speed < self.downshift_speed(want - 1, pedal) and gear - want < limit:
            want -= 1
        return want

    def _band(self, gear, pedal):
        """(down, up) [m/s]: `gear` goes down below `down`, up above `up` (-inf, inf: it
        cannot), at `pedal`; as :meth:`target`'s first steps decide it."""
        up = self.upshift_speed(gear, pedal) if gear < self.top and gear in self.upshift \
            else math.inf
        down = self.downshift_speed(gear - 1, pedal) if gear > 1 and (gear - 1) in \
            self.upshift else -math.inf
        return down, up


def interpolate(x, xp, fp):
    """`fp` over the increasing breakpoints `xp` at `x`, linear between them and held outside
    them: numpy's ``interp`` for one value, to the last bit (the same formula), without the
    array round trip that cost a schedule read each tick 10 us."""
    if x <= xp[0]:
        return float(fp[0])
    if x >= xp[-1]:
        return float(fp[-1])
    j = bisect.bisect_right(xp, x) - 1
    if xp[j] == x:
        return float(fp[j])
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return float(slope * (x - xp[j]) + fp[j])


def schedule_path(spec):
    """A schedule file by path, or by the name of a bundled one (``config/schedules/NAME.yaml``)."""
    from pathlib import Path
    path = Path(spec)
    if not path.is_file() and path.suffix == "" and path.name == str(spec):
        bundled = config_path("schedules", f"{spec}.yaml")
        if bundled.is_file():
            return bundled
    return path


def load_schedule(path):
    """Read a schedule file; ConfigError naming the file, the field and the value."""
    return load_yaml_file(path, "shift schedule", schedule_from_dict)


def schedule_from_dict(data):
    """Build a :class:`ShiftSchedule` from a loaded mapping (see the module docstring)."""
    mapping(data, "schedule", required=("pedal", "upshift", "downshift_fraction"))
    pedal = [number(v, f"pedal[{j}]") for j, v in enumerate(sequence(data["pedal"], "pedal", 1))]
    if any(b <= a for a, b in zip(pedal, pedal[1:])) or pedal[0] < 0.0 or pedal[-1] > 1.0:
        raise ConfigError(f"pedal: breakpoints must rise strictly within 0..1, got {pedal}")
    lines = mapping(data["upshift"], "upshift",
                    optional=data["upshift"].keys() if isinstance(data["upshift"], dict) else ())
    upshift = {}
    for key, speeds in lines.items():
        try:
            gear = int(key)
        except (TypeError, ValueError):
            raise ConfigError(f"upshift.{key}: expected a forward gear number") from None
        values = [number(v, f"upshift.{key}[{j}]") for j, v in
                  enumerate(sequence(speeds, f"upshift.{key}", len(pedal)))]
        if len(values) != len(pedal):
            raise ConfigError(f"upshift.{key}: {len(values)} speeds for {len(pedal)} pedal "
                              "breakpoints")
        upshift[gear] = tuple(values)
    gears = sorted(upshift)
    if gears != list(range(1, len(gears) + 1)):
        raise ConfigError(f"upshift: lines for gears 1..n without gaps, got {gears}")
    for g in gears[1:]:
        if any(b <= a for a, b in zip(upshift[g - 1], upshift[g])):
            raise ConfigError(f"upshift.{g}: each line must lie above the one before it")
    frac = number(data["downshift_fraction"], "downshift_fraction")
    if not 0.0 < frac < 1.0:
        raise ConfigError(f"downshift_fraction: {frac!r} must be between 0 and 1 (hysteresis)")
    return ShiftSchedule(pedal=tuple(pedal), upshift=upshift, downshift_fraction=frac)
