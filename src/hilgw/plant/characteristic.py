"""Static characteristics: monotone cubic Hermite (PCHIP) interpolation of a table.

The paper evaluates the static characteristics f1..f4 with LabVIEW's Hermite
interpolation; the equivalent is Fritsch-Carlson monotone cubic interpolation, which is
what ``scipy.interpolate.PchipInterpolator`` implements. We implement the same formulas
here in plain Python because the plant evaluates several characteristics on every solver
step on scalars, where a scipy call costs more than the whole plant step, and because the
CAN-only start-up path must not import scipy. ``tests/test_characteristic.py`` checks the
values against scipy's implementation.

Outside the table the characteristic holds its end values (no extrapolation): an engine
map is not trusted beyond the points it was measured at.

Per-step cost: a characteristic remembers its last argument and value
(:meth:`Characteristic.value`). A plant in a steady state sits on a floating-point fixed
point, so most solver steps ask every characteristic the same argument again (about 85 %
of the lookups of the Table-2 program), and a comparison replaces the bisection.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from itertools import pairwise

from hilgw.errors import ConfigError


def _sign(value: float) -> int:
    return (value > 0) - (value < 0)


def _pchip_slopes(xs: Sequence[float], ys: Sequence[float]) -> list[float]:
    """Node derivatives by Fritsch-Carlson, with scipy's one-sided end conditions."""
    n = len(xs)
    h = [xs[k + 1] - xs[k] for k in range(n - 1)]
    m = [(ys[k + 1] - ys[k]) / h[k] for k in range(n - 1)]
    if n == 2:
        return [m[0], m[0]]
    d = [0.0] * n
    for k in range(1, n - 1):
        if _sign(m[k - 1]) * _sign(m[k]) <= 0:
            d[k] = 0.0
        else:
            w1 = 2.0 * h[k] + h[k - 1]
            w2 = h[k] + 2.0 * h[k - 1]
            d[k] = (w1 + w2) / (w1 / m[k - 1] + w2 / m[k])
    d[0] = _edge_slope(h[0], h[1], m[0], m[1])
    d[-1] = _edge_slope(h[-1], h[-2], m[-1], m[-2])
    return d


def _edge_slope(h0: float, h1: float, m0: float, m1: float) -> float:
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if _sign(d) != _sign(m0):
        return 0.0
    if _sign(m0) != _sign(m1) and abs(d) > abs(3.0 * m0):
        return 3.0 * m0
    return d


class Characteristic:
    """y = f(x) from a table, monotone cubic Hermite between points, held outside.

    ``name`` and ``unit`` strings only label error messages and exports.
    """

    __slots__ = (
        "_c1",
        "_c2",
        "_c3",
        "_last",
        "_pieces",
        "_rising",
        "_x_first",
        "_x_last",
        "_y_first",
        "_y_last",
        "name",
        "x_unit",
        "xs",
        "y_unit",
        "ys",
    )

    def __init__(
        self,
        xs: Sequence[float],
        ys: Sequence[float],
        *,
        name: str = "characteristic",
        x_unit: str = "",
        y_unit: str = "",
    ) -> None:
        if len(xs) != len(ys):
            raise ConfigError(f"{len(xs)} x values but {len(ys)} y values", field=name)
        if len(xs) < 2:
            raise ConfigError("needs at least two points", field=name)
        if not all(math.isfinite(v) for v in (*xs, *ys)):
            raise ConfigError("values must be finite numbers", field=name)
        if any(b <= a for a, b in pairwise(xs)):
            raise ConfigError("x values must be strictly increasing", field=name)
        self.name = name
        self.x_unit = x_unit
        self.y_unit = y_unit
        self.xs = [float(v) for v in xs]
        self.ys = [float(v) for v in ys]
        d = _pchip_slopes(self.xs, self.ys)
        self._c1: list[float] = []
        self._c2: list[float] = []
        self._c3: list[float] = []
        for k in range(len(self.xs) - 1):
            h = self.xs[k + 1] - self.xs[k]
            secant = (self.ys[k + 1] - self.ys[k]) / h
            self._c1.append(d[k])
            self._c2.append((3.0 * secant - 2.0 * d[k] - d[k + 1]) / h)
            self._c3.append((d[k] + d[k + 1] - 2.0 * secant) / (h * h))
        # one tuple per interval: the hot path unpacks it in a single lookup
        self._pieces = [
            (self.xs[k], self.ys[k], self._c1[k], self._c2[k], self._c3[k])
            for k in range(len(self.xs) - 1)
        ]
        # the table's ends, for the hold outside it without indexing on the hot path
        self._x_first, self._x_last = self.xs[0], self.xs[-1]
        self._y_first, self._y_last = self.ys[0], self.ys[-1]
        ys = self.ys
        self._rising = ys[-1] > ys[0] and all(b >= a for a, b in pairwise(ys))
        #: (argument, value) of the last lookup: one tuple, so a reader on another thread
        #: never pairs one lookup's argument with another's value (NaN: none yet)
        self._last = (math.nan, math.nan)

    @property
    def is_rising(self) -> bool:
        """True when y never falls and rises overall (so the inverse exists; checked once:
        :meth:`inverse` asks on every call)."""
        return self._rising

    def value(self, x: float) -> float:
        """y = f(x): the same as calling the characteristic, cheaper on the hot path (a
        bound method call skips the ``__call__`` slot), and the last value is reused for
        the same argument."""
        last_x, last_y = self._last
        if x == last_x:
            return last_y
        if x <= self._x_first:
            y = self._y_first
        elif x >= self._x_last:
            y = self._y_last
        else:
            x0, y0, c1, c2, c3 = self._pieces[bisect_right(self.xs, x) - 1]
            t = x - x0
            y = y0 + t * (c1 + t * (c2 + t * c3))
        self._last = (x, y)
        return y

    def __call__(self, x: float) -> float:
        """The same as :meth:`value` (a def, not an alias: mypyc compiles no alias)."""
        return self.value(x)

    def slope(self, x: float) -> float:
        """dy/dx at x (zero outside the table, where the value is held)."""
        xs = self.xs
        if x < xs[0] or x > xs[-1]:
            return 0.0
        k = min(bisect_right(xs, x) - 1, len(xs) - 2)
        t = x - xs[k]
        return self._c1[k] + t * (2.0 * self._c2[k] + 3.0 * t * self._c3[k])

    def inverse(self, y: float) -> float:
        """The x with f(x) = y, for a rising table; clamped to the table.

        Where the table is flat at y (a plateau), an x on that plateau is returned.

        PCHIP keeps each interval monotone, so the root inside the bracketing interval is
        unique; safeguarded Newton from the secant guess converges in a few iterations.
        """
        if not self.is_rising:
            raise ConfigError("inverse needs y values that never fall", field=self.name)
        ys = self.ys
        if y <= ys[0]:
            return self.xs[0]
        if y >= ys[-1]:
            return self.xs[-1]
        k = bisect_right(ys, y) - 1
        lo, hi = self.xs[k], self.xs[k + 1]
        x = lo + (hi - lo) * (y - ys[k]) / (ys[k + 1] - ys[k])
        for _ in range(50):
            err = self.value(x) - y
            if err > 0.0:
                hi = x
            else:
                lo = x
            if abs(err) <= 1e-12 * max(1.0, abs(y)) or hi - lo <= 1e-12 * max(1.0, abs(x)):
                return x
            s = self.slope(x)
            step = x - err / s if s > 0.0 else 0.5 * (lo + hi)
            x = step if lo < step < hi else 0.5 * (lo + hi)
        return x
