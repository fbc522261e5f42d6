"""Piecewise-linear tables of one variable (engine torque against speed, converter capacity
against speed ratio), held constant outside their points; checked when read."""
from bisect import bisect_right

from .validate import ConfigError, number, sequence


class Table:
    """y(x) through points ``(x_i, y_i)``, x strictly increasing; constant outside.

    A plain-Python bisection: it sits in the real-time step, where numpy's call overhead for
    one value costs more than the search.
    """

    def __init__(self, xs, ys):
        self.xs, self.ys = [float(x) for x in xs], [float(y) for y in ys]

    def __call__(self, x):
        xs, ys = self.xs, self.ys
        if x <= xs[0]:
            return ys[0]
        if x >= xs[-1]:
            return ys[-1]
        k = bisect_right(xs, x)
        x0, x1 = xs[k - 1], xs[k]
        return ys[k - 1] + (ys[k] - ys[k - 1]) * (x - x0) / (x1 - x0)

    @classmethod
    def from_points(cls, points, field, check_y=number, min_points=2):
        """Read ``[[x, y], ...]``; ConfigError naming `field`, the point and the value."""
        sequence(points, field, min_len=min_points)
        xs, ys = [], []
        for j, point in enumerate(points):
            if not isinstance(point, (list, tuple)) or len(point) != 2:
                raise ConfigError(f"{field}[{j}]: expected an [x, y] pair, got {point!r}")
            x = number(point[0], f"{field}[{j}][0]")
            if xs and x <= xs[-1]:
                raise ConfigError(f"{field}[{j}]: x must increase strictly, got {point[0]!r} "
                                  f"after {xs[-1]!r}")
            xs.append(x)
            ys.append(check_y(point[1], f"{field}[{j}][1]"))
        return cls(xs, ys)
