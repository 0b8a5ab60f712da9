"""The path curves in a robot's frame {R} (thesis 4.3.2, eq. 4-6, 4-7; thesis 3.3, eq. 3-1 ... 3-4): the order-2 parabola, the order-3 cubic and the arc for abeam targets, shared by the lead's global planner and the barrel's local planner.

Every path starts at the robot's position along its heading (+Rx, or -Rx when driving
backwards) and ends at the target (Rx_f, Ry_f); all offer `x_f`, `length`, `direction` (+1
forwards, -1 backwards), `x_at(s)` and `pose_at(s)` -> (Rx, Ry, Rpsi). `plan_local_path()` chooses:

* `Parabola`: Ry = C Rx^2, C = Ry_f / Rx_f^2 (eq. 4-6), the three constraints (1)-(3). The arc
  length s is inverted exactly (Newton on the closed form of eq. 4-9).
* `Cubic`: Ry = C2 Rx^2 + C3 Rx^3 (eq. 4-7) when the final heading Rpsi_f is also imposed
  (constraint (4)). Its length has no closed form: composite 8-point Gauss-Legendre quadrature on
  panels narrow enough for the integrand's nearest complex singularity gives a cumulative table;
  `x_at` interpolates the table (piecewise linear, monotone) and refines by Newton on the exact
  integral. Rpsi_f is the robot's final yaw in {R} (Rpsi_f = psi_f - psi_i, eq. 4-5); a path that
  is a function of Rx keeps the robot's yaw within (-90, 90) deg, so |Rpsi_f| >= 90 deg (after
  wrapping) is rejected with `UnreachableHeading`.
* `Arc`: for abeam targets, |Rx_f| < `singular_tolerance`, where no polynomial path exists (the
  singularity of thesis 4.3.2; `Parabola.to` and `Cubic.to` raise `SingularPath` there): the
  circular arc tangent to the robot's heading at the start through the target, radius
  R = (Rx_f^2 + Ry_f^2) / (2 Ry_f), the thesis's semicircle when Rx_f = 0. It is one segment driven
  by the same time law s(t) as the other paths, so the wheel rates stay continuous (the thesis's
  objection to turn-and-go).

Targets behind the robot (Rx_f < 0) are reached along the same kind of path driving backwards.
A target at the start (closer than `MIN_DISTANCE`) raises `TargetAtStart`. All errors are
`ValueError` subclasses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .geometry import wrap_angle

MIN_DISTANCE = 1e-3   # m: a target closer than this to the start is no motion
SINGULAR_TOLERANCE = 0.05   # m: below this |Rx_f| there is no parabola (eq. 4-6) nor order-3 curve (eq. 4-7)
ARC_BACKWARDS_EPS = 1e-9   # m: an Arc drives backwards only for x_f below -this (not for round-off of an abeam target)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


class SingularPath(ValueError):
    """The target is abeam of the robot (Rx_f ~ 0): no polynomial path of eq. 4-6 / 4-7 exists (thesis 4.3.2)."""


class UnreachableHeading(ValueError):
    """The final heading Rpsi_f cannot be met by the order-3 path of eq. 4-7 (|Rpsi_f| >= 90 deg)."""


class TargetAtStart(ValueError):
    """The target coincides with the start (closer than MIN_DISTANCE): there is no path to plan."""


class PlanarPath(Protocol):
    """What waypoints() and wheel_setpoints() need of a path in {R} (Parabola, Cubic, Arc)."""

    x_f: float

    @property
    def length(self) -> float: ...

    @property
    def direction(self) -> float: ...

    def x_at(self, s: float) -> float: ...

    def pose_at(self, s: float) -> tuple[float, float, float]: ...


def parabola_length(x: float, c: float) -> float:
    """eq. 4-9: arc length of Ry = C Rx^2 from 0 to Rx = x (signed like x)."""
    if abs(c) < 1e-12:
        return x
    u = 2.0 * c * x
    return (u * math.sqrt(1.0 + u * u) + math.asinh(u)) / (4.0 * c)


def _check_finite(**values) -> None:
    bad = [f"{k} = {v}" for k, v in values.items() if v is not None and not math.isfinite(v)]
    if bad:
        raise ValueError("not finite: " + ", ".join(bad))


def _sinc(u: float) -> float:
    """sin(u) / u, 1 at u = 0."""
    return math.sin(u) / u if abs(u) > 1e-8 else 1.0 - u * u / 6.0


class _FunctionOfRx:
    """A path that is a function Ry(Rx) from Rx = 0 to x_f: it drives forwards for x_f > 0, backwards for x_f < 0."""

    x_f: float

    @property
    def direction(self) -> float:
        """+1 driving forwards, -1 backwards."""
        return 1.0 if self.x_f > 0 else -1.0


@dataclass(frozen=True)
class Parabola(_FunctionOfRx):
    """The order-2 path in {R} (eq. 4-6): Ry = C Rx^2, Rx from 0 to x_f."""
    x_f: float
    c: float

    @classmethod
    def to(cls, rx_f: float, ry_f: float, singular_tolerance: float = SINGULAR_TOLERANCE) -> Parabola:
        if abs(rx_f) < singular_tolerance:
            raise SingularPath(f"target abeam: Rx_f = {rx_f:.3f} m (|Rx_f| < {singular_tolerance} m)")
        return cls(rx_f, ry_f / rx_f**2)

    @property
    def length(self) -> float:
        return abs(parabola_length(self.x_f, self.c))

    def x_at(self, s: float) -> float:
        """Rx at arc length s >= 0 from the start: exact inversion of eq. 4-9 (Newton, quadratic convergence)."""
        target = self.direction * s
        x = target
        for _ in range(30):
            f = parabola_length(x, self.c) - target
            step = f / math.sqrt(1.0 + (2.0 * self.c * x) ** 2)     # d length / dx
            x -= step
            if abs(step) < 1e-13:
                break
        return x

    def pose_at(self, s: float):
        """(Rx, Ry, heading of travel in {R}) at arc length s; backwards travel keeps the robot's heading."""
        x = self.x_at(s)
        return x, self.c * x * x, math.atan(2.0 * self.c * x)

    def poses(self, s) -> np.ndarray:
        """pose_at for an array of arc lengths, (n, 3): the same Newton inversion of eq. 4-9, vectorized."""
        target = self.direction * np.asarray(s, dtype=float)
        x, c = target.copy(), self.c
        for _ in range(30):
            if abs(c) < 1e-12:
                f = x - target
            else:
                u = 2.0 * c * x
                f = (u * np.sqrt(1.0 + u * u) + np.arcsinh(u)) / (4.0 * c) - target
            step = f / np.sqrt(1.0 + (2.0 * c * x) ** 2)
            x = x - step
            if not len(x) or np.max(np.abs(step)) < 1e-13:
                break
        return np.column_stack([x, c * x * x, np.arctan(2.0 * c * x)])


@dataclass(frozen=True)
class Cubic(_FunctionOfRx):
    """The order-3 path in {R} (eq. 4-7): Ry = C2 Rx^2 + C3 Rx^3, Rx from 0 to x_f, final heading imposed (constraint 4)."""
    x_f: float
    c2: float
    c3: float
    _nodes: np.ndarray = field(init=False, repr=False, compare=False)   # Rx at the panel edges, 0 ... x_f
    _cum: np.ndarray = field(init=False, repr=False, compare=False)     # arc length from the start there

    @classmethod
    def to(cls, rx_f: float, ry_f: float, rpsi_f: float, singular_tolerance: float = SINGULAR_TOLERANCE) -> Cubic:
        """The cubic through (rx_f, ry_f) with yaw rpsi_f (rad, in {R}) there: C3 = (tan Rpsi_f - 2 Ry_f/Rx_f) / Rx_f^2, C2 = (3 Ry_f/Rx_f - tan Rpsi_f) / Rx_f."""
        _check_finite(rx_f=rx_f, ry_f=ry_f, rpsi_f=rpsi_f)
        if abs(rx_f) < singular_tolerance:
            raise SingularPath(f"target abeam: Rx_f = {rx_f:.3f} m (|Rx_f| < {singular_tolerance} m)")
        psi = wrap_angle(float(rpsi_f))
        if abs(psi) >= math.pi / 2:
            raise UnreachableHeading(
                f"final heading Rpsi_f = {math.degrees(psi):.1f} deg for target ({rx_f:.3f}, {ry_f:.3f}) m turns "
                f"the direction of travel by {abs(math.degrees(psi)):.1f} deg >= 90 deg: the order-3 path "
                f"(eq. 4-7) keeps the heading within +-90 deg of the start's")
        tan_f, slope = math.tan(psi), ry_f / rx_f
        return cls(rx_f, (3.0 * slope - tan_f) / rx_f, (tan_f - 2.0 * slope) / rx_f**2)

    def __post_init__(self):
        _check_finite(x_f=self.x_f, c2=self.c2, c3=self.c3)
        if self.x_f == 0.0:
            raise SingularPath("target abeam: Rx_f = 0 m, no order-3 path")
        # Panels narrow against the nearest complex zero of 1 + F'(z)^2 (distance >= 1/|F''|):
        # h |F''| <= 0.5 puts it >= 4 half-widths away, so 8-point Gauss-Legendre is at round-off.
        curv = max(abs(2.0 * self.c2), abs(2.0 * self.c2 + 6.0 * self.c3 * self.x_f))
        n = int(min(20000, max(16, math.ceil(abs(self.x_f) * curv / 0.5))))
        nodes = np.linspace(0.0, self.x_f, n + 1)
        mid, half = (nodes[:-1] + nodes[1:]) / 2.0, np.diff(nodes) / 2.0
        u = mid[:, None] + half[:, None] * _GL_X[None, :]
        seg = np.abs(half) * (self._speed(u) @ _GL_W)
        object.__setattr__(self, "_nodes", nodes)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    def _slope(self, x):
        return 2.0 * self.c2 * x + 3.0 * self.c3 * x * x

    def _speed(self, x):
        """d(arc length)/d|Rx| = sqrt(1 + F'(Rx)^2)."""
        return np.sqrt(1.0 + self._slope(x) ** 2)

    @property
    def length(self) -> float:
        return float(self._cum[-1])

    def length_to(self, x: float) -> float:
        """Arc length from the start to Rx = x (signed like x): table plus Gauss-Legendre on the last panel."""
        k = int(np.clip(np.searchsorted(self._nodes * self.direction, x * self.direction, side="right") - 1,
                        0, len(self._nodes) - 2))
        a = float(self._nodes[k])
        half = (x - a) / 2.0
        return self.direction * float(self._cum[k]) + half * float(self._speed(a + half + half * _GL_X) @ _GL_W)

    def x_at(self, s: float) -> float:
        """Rx at arc length s (clipped to 0 ... length): monotone interpolation of the table, then Newton."""
        s = min(max(float(s), 0.0), self.length)
        x = float(np.interp(s, self._cum, self._nodes))
        for _ in range(20):
            step = (self.length_to(x) - self.direction * s) / float(self._speed(x))
            x -= step
            if abs(step) < 1e-14 * max(1.0, abs(x)):
                break
        return x

    def pose_at(self, s: float):
        """(Rx, Ry, yaw in {R}) at arc length s; backwards travel keeps the robot's heading along the tangent."""
        x = self.x_at(s)
        return x, self.c2 * x * x + self.c3 * x**3, math.atan(float(self._slope(x)))


@dataclass(frozen=True)
class Arc:
    """A circular arc in {R} from the origin, tangent to Rx, to (x_f, y_f): radius R = (x_f^2 + y_f^2) / (2 y_f), the semicircle of thesis 4.3.2 when x_f = 0."""
    x_f: float
    y_f: float

    @classmethod
    def to(cls, rx_f: float, ry_f: float) -> Arc:
        return cls(rx_f, ry_f)

    def __post_init__(self):
        _check_finite(x_f=self.x_f, y_f=self.y_f)
        if math.hypot(self.x_f, self.y_f) < MIN_DISTANCE:
            raise TargetAtStart(f"target ({self.x_f:.4f}, {self.y_f:.4f}) m is at the start "
                                f"(closer than {MIN_DISTANCE * 1000:.0f} mm): no path")

    @property
    def direction(self) -> float:
        """+1 driving forwards, -1 backwards (x_f < -ARC_BACKWARDS_EPS: round-off about x_f = 0 drives forwards)."""
        return -1.0 if self.x_f < -ARC_BACKWARDS_EPS else 1.0

    @property
    def curvature(self) -> float:
        """1/R = 2 y_f / (x_f^2 + y_f^2): yaw change per metre driven along the robot's +x (left > 0)."""
        return 2.0 * self.y_f / (self.x_f**2 + self.y_f**2)

    @property
    def radius(self) -> float:
        """Signed radius R (centre at (0, R)); inf for a straight line."""
        k = self.curvature
        return math.inf if k == 0.0 else 1.0 / k

    @property
    def turn(self) -> float:
        """Total yaw change: twice the chord angle, |turn| <= 180 deg (180 for the semicircle; a hair more for -1 nm < x_f < 0)."""
        d = self.direction
        return 2.0 * math.atan2(d * self.y_f, d * self.x_f)

    @property
    def length(self) -> float:
        return math.hypot(self.x_f, self.y_f) / _sinc(self.turn / 2.0)

    def x_at(self, s: float) -> float:
        return self.pose_at(s)[0]

    def pose_at(self, s: float):
        """(Rx, Ry, yaw in {R}) at arc length s: (R sin psi, R (1 - cos psi), psi), psi = sigma / R, sigma = direction s."""
        sigma = self.direction * s
        psi = self.curvature * sigma
        return sigma * _sinc(psi), sigma * psi / 2.0 * _sinc(psi / 2.0) ** 2, psi


def plan_local_path(rx_f: float, ry_f: float, rpsi_f: float | None = None, singular_tolerance: float = SINGULAR_TOLERANCE):
    """The path to (rx_f, ry_f) in {R}: Parabola (eq. 4-6), Cubic (eq. 4-7) if the final yaw rpsi_f is given, Arc if the target is abeam."""
    _check_finite(rx_f=rx_f, ry_f=ry_f, rpsi_f=rpsi_f)
    if math.hypot(rx_f, ry_f) < MIN_DISTANCE:
        raise TargetAtStart(f"target ({rx_f:.4f}, {ry_f:.4f}) m is at the start "
                            f"(closer than {MIN_DISTANCE * 1000:.0f} mm): no path")
    if abs(rx_f) < singular_tolerance:
        if rpsi_f is not None:
            arc = Arc(rx_f, ry_f)
            raise SingularPath(
                f"target abeam: Rx_f = {rx_f:.3f} m (|Rx_f| < {singular_tolerance} m) with final heading "
                f"Rpsi_f = {math.degrees(rpsi_f):.1f} deg: no single smooth path meets both (the arc ends at "
                f"{math.degrees(arc.turn):.1f} deg); turn in place, or move without the final heading")
        return Arc(rx_f, ry_f)
    if rpsi_f is None:
        return Parabola.to(rx_f, ry_f, singular_tolerance)
    return Cubic.to(rx_f, ry_f, rpsi_f, singular_tolerance)
