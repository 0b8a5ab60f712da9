"""Local trajectory (thesis 4.3.2): parabola, cubic and arc paths, the cubic time law, wheel set points by dead reckoning."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_barrel.dead_reckoning import DeadReckoning
from rsb_barrel.trajectory import cubic_time_law, thesis_waypoints, waypoints, wheel_setpoints
from rsb_common.geometry import to_map_frame, to_robot_frame
from rsb_common.paths import (
    Arc,
    Cubic,
    Parabola,
    SingularPath,
    TargetAtStart,
    UnreachableHeading,
    parabola_length,
    plan_local_path,
)


@pytest.mark.parametrize("target", [(1.0, 1.0), (1.5, -0.4), (-1.0, 0.8), (-0.7, -1.2), (2.0, 0.0)])
def test_path_boundary_conditions_in_every_quadrant(target):
    p = Parabola.to(*target)
    w, s = waypoints(p, 5.0, 0.05)
    assert w[-1][:2] == pytest.approx(target, abs=1e-9)             # reaches the target at T
    assert s[-1] == pytest.approx(p.length)
    x, y, psi = p.pose_at(1e-6)
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-5) and psi == pytest.approx(0.0, abs=1e-4)   # starts along +x
    assert math.copysign(1, x) == math.copysign(1, target[0])          # backwards when the target is behind


def test_cubic_time_law_has_zero_speed_at_both_ends():
    s = cubic_time_law(2.0, 4.0, [0.0, 1e-4, 2.0, 4.0 - 1e-4, 4.0])
    assert s[0] == 0.0 and s[-1] == 2.0 and s[2] == pytest.approx(1.0)
    assert s[1] / 1e-4 < 1e-3 and (2.0 - s[3]) / 1e-4 < 1e-3


def test_arc_length_inversion_is_exact():
    p = Parabola.to(1.0, 1.0)
    for s in np.linspace(0, p.length, 17):
        assert abs(parabola_length(p.x_at(s), p.c)) == pytest.approx(s, abs=1e-12)


def test_thesis_iteration_error_below_0_7_percent():
    """Thesis 4.3.2: (1, 1) in 5 s at 0.05 s accumulates less than 0.7 % error."""
    p = Parabola.to(1.0, 1.0)
    end = thesis_waypoints(p, 5.0, 0.05)[-1]
    rel = math.hypot(end[0] - 1.0, end[1] - 1.0) / p.length
    assert 0.001 < rel < 0.007


def test_singular_target_abeam():
    """No parabola (or cubic) abeam (thesis 4.3.2); plan_local_path takes the arc there instead."""
    with pytest.raises(SingularPath, match="abeam"):
        Parabola.to(0.01, 1.0)
    with pytest.raises(SingularPath, match="abeam"):
        Cubic.to(0.01, 1.0, 0.5)
    assert isinstance(plan_local_path(0.01, 1.0), Arc)


def test_wheel_setpoints_reproduce_the_path_by_dead_reckoning():
    """Dead reckoning of the planned wheel angles lands on every waypoint (inverse of eq. 4-13 ... 4-15)."""
    start = (2.0, -1.0, 0.4)
    p = Parabola.to(*to_robot_frame(start, (3.0, 0.5)))
    w, s = waypoints(p, 5.0, 0.01)
    sp = wheel_setpoints(p, s, 0.1, 0.4)
    dr = DeadReckoning(0.1, 0.4, start)
    dr.update(0.0, 0.0)
    for (left, right), want in zip(sp, to_map_frame(start, w), strict=False):
        dr.update(left, right)
        assert (dr.x, dr.y) == pytest.approx(want[:2], abs=2e-4)
    assert (dr.x, dr.y) == pytest.approx((3.0, 0.5), abs=1e-4)


QUADRANT_TARGETS = [(1.0, 1.0), (1.5, -0.4), (-1.0, 0.8), (-0.7, -1.2), (2.0, 0.0), (0.06, 1.5)]
HEADINGS_DEG = [-75.0, -30.0, 0.0, 20.0, 60.0, 85.0]


@pytest.mark.parametrize("target", QUADRANT_TARGETS)
@pytest.mark.parametrize("heading_deg", HEADINGS_DEG)
def test_cubic_boundary_conditions_in_every_quadrant(target, heading_deg):
    """eq. 4-7 with constraints (1)-(4): starts at the origin along Rx, ends at the target with the imposed yaw."""
    psi_f = math.radians(heading_deg)
    p = Cubic.to(*target, psi_f)
    x_f, y_f = target
    assert p.c2 * x_f**2 + p.c3 * x_f**3 == pytest.approx(y_f, abs=1e-12)                   # F(Rx_f) = Ry_f
    assert 2 * p.c2 * x_f + 3 * p.c3 * x_f**2 == pytest.approx(math.tan(psi_f), rel=1e-12)  # F'(Rx_f) = tan
    assert p.pose_at(0.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    x, y, psi = p.pose_at(1e-9)
    assert abs(psi) < 1e-5 and abs(y) < 1e-14                                  # initial heading along Rx
    assert p.direction == math.copysign(1, x_f) and math.copysign(1, x) == p.direction   # backwards when behind
    assert p.pose_at(p.length) == pytest.approx((x_f, y_f, psi_f), abs=1e-9)
    w, s = waypoints(p, 5.0, 0.05)
    assert w[-1] == pytest.approx((x_f, y_f, psi_f), abs=1e-9) and s[-1] == p.length
    assert np.all(np.diff(w[:, 0]) * p.direction > 0)                        # Rx advances monotonically


@pytest.mark.parametrize("target,heading_deg", [((1.0, 1.0), 0.0), ((-1.0, 0.5), 17.0), ((2.0, -1.0), 80.0),
                                                ((0.06, 2.0), -80.0), ((1.0, 0.0), 89.0)])
def test_cubic_length_and_inversion_against_adaptive_quadrature(target, heading_deg):
    """The Gauss-Legendre table and x_at agree with scipy's adaptive quadrature of sqrt(1 + F'^2) to 1e-9 m."""
    from scipy.integrate import quad
    p = Cubic.to(*target, math.radians(heading_deg))

    def arc(x):
        return abs(quad(lambda u: math.sqrt(1 + (2 * p.c2 * u + 3 * p.c3 * u * u) ** 2), 0.0, x,
                        epsabs=1e-13, epsrel=1e-13, limit=1000)[0])

    assert p.length == pytest.approx(arc(p.x_f), abs=1e-9)
    xs = [p.x_at(s) for s in np.linspace(0.0, p.length, 41)]
    for s, x in zip(np.linspace(0.0, p.length, 41), xs, strict=True):
        assert arc(x) == pytest.approx(s, abs=1e-9)
    assert np.all(np.diff(xs) * p.direction > 0)


def test_cubic_with_the_parabolas_own_final_heading_is_the_parabola():
    """Imposing the parabola's final heading atan(2 Ry_f / Rx_f) gives C3 = 0 and the closed-form length of eq. 4-9."""
    for target in [(1.0, 1.0), (-0.8, 0.3), (1.2, -2.0)]:
        par = Parabola.to(*target)
        cub = Cubic.to(*target, math.atan(2 * target[1] / target[0]))
        assert cub.c3 == pytest.approx(0.0, abs=1e-12) and cub.c2 == pytest.approx(par.c, rel=1e-12)
        assert cub.length == pytest.approx(par.length, rel=1e-13)
        for s in np.linspace(0.0, par.length, 9):
            assert cub.x_at(s) == pytest.approx(par.x_at(s), abs=1e-12)


@pytest.mark.parametrize("target,heading_deg,shown", [((1.0, 1.0), 90.0, "90.0"), ((1.0, 1.0), -90.0, "-90.0"),
                                                      ((1.0, -0.5), 120.0, "120.0"), ((-1.0, 0.5), 180.0, "180.0"),
                                                      ((-1.0, -0.5), -135.0, "-135.0"), ((1.0, 0.0), 270.0, "-90.0")])
def test_cubic_rejects_headings_it_cannot_meet(target, heading_deg, shown):
    with pytest.raises(UnreachableHeading, match=rf"Rpsi_f = {shown} deg .*>= 90 deg") as exc:
        Cubic.to(*target, math.radians(heading_deg))
    assert f"({target[0]:.3f}, {target[1]:.3f})" in str(exc.value) and isinstance(exc.value, ValueError)
    with pytest.raises(UnreachableHeading):
        plan_local_path(*target, math.radians(heading_deg))


ARC_TARGETS = [(0.0, 1.0), (0.0, -1.0), (0.0, 0.3), (0.03, 0.8), (-0.03, 0.8), (0.03, -0.5), (-0.03, -0.5)]


@pytest.mark.parametrize("target", ARC_TARGETS)
def test_arc_boundary_conditions_abeam_and_near_abeam(target):
    """Tangent to the robot's heading at the start, on one circle of radius (x^2 + y^2) / (2 y), ends at the target."""
    a = Arc.to(*target)
    x_f, y_f = target
    assert a.radius == pytest.approx((x_f**2 + y_f**2) / (2 * y_f), rel=1e-14)
    assert a.pose_at(0.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    x, y, psi = a.pose_at(1e-6)
    assert abs(psi) < 1e-5 and abs(y) < 1e-11 and math.copysign(1, x) == a.direction   # along +x, or -x backwards
    assert a.direction == (-1.0 if x_f < 0 else 1.0)
    end = a.pose_at(a.length)
    assert end[:2] == pytest.approx(target, abs=1e-12)
    assert end[2] == pytest.approx(a.turn, abs=1e-12) and 170 < abs(math.degrees(a.turn)) <= 180
    for s in np.linspace(0.0, a.length, 13):                     # every point on the circle, centre (0, R)
        px, py, ppsi = a.pose_at(s)
        assert math.hypot(px, py - a.radius) == pytest.approx(abs(a.radius), abs=1e-12)
        assert ppsi == pytest.approx(a.curvature * a.direction * s, abs=1e-12)   # constant curvature
    w, s = waypoints(a, 4.0, 0.05)
    assert w[-1] == pytest.approx((x_f, y_f, a.turn), abs=1e-12)


def test_arc_abeam_is_the_thesis_semicircle():
    """Rx_f = 0: centre midway between start and target, length pi |y| / 2, the robot ends turned by 180 deg."""
    for y_f in (1.0, -0.6):
        a = Arc.to(0.0, y_f)
        assert a.radius == pytest.approx(y_f / 2) and a.length == pytest.approx(math.pi * abs(y_f) / 2)
        assert a.turn == pytest.approx(math.copysign(math.pi, y_f)) and a.direction == 1.0
        x, y, _ = a.pose_at(a.length / 2)
        assert (x, y) == pytest.approx((abs(y_f) / 2, y_f / 2), abs=1e-12)   # farthest point ahead of the robot


def test_arc_near_abeam_tends_to_the_semicircle():
    b = Arc.to(0.0, 1.0)
    for x_f in (1e-6, -1e-12, -0.0):      # round-off about an abeam target does not flip the direction of travel
        a = Arc.to(x_f, 1.0)
        assert a.direction == 1.0 and a.pose_at(a.length) == pytest.approx((x_f, 1.0, a.turn), abs=1e-12)
        assert a.length == pytest.approx(b.length, abs=1e-5) and a.turn == pytest.approx(b.turn, abs=1e-5)
    assert Arc.to(-1e-6, 1.0).direction == -1.0


def test_plan_path_chooses_parabola_cubic_or_arc():
    assert isinstance(plan_local_path(1.0, 1.0), Parabola)
    assert isinstance(plan_local_path(1.0, 1.0, 0.3), Cubic)
    back = plan_local_path(-1.0, 0.5)
    assert isinstance(back, Parabola) and back.direction == -1.0
    back = plan_local_path(-1.0, 0.5, -0.2)
    assert isinstance(back, Cubic) and back.direction == -1.0
    for target in [(0.0, 1.0), (0.0, -1.0), (0.03, 0.8), (-0.049, -1.0), (0.04, 0.0)]:
        assert isinstance(plan_local_path(*target), Arc), target
    assert isinstance(plan_local_path(0.05, 1.0), Parabola)                    # the tolerance boundary
    assert isinstance(plan_local_path(0.03, 0.8, singular_tolerance=0.02), Parabola)
    assert plan_local_path(1.0, 1.0) == Parabola.to(1.0, 1.0)
    assert plan_local_path(1.0, 1.0, 0.3) == Cubic.to(1.0, 1.0, 0.3)


@pytest.mark.parametrize("args,exc,text", [
    ((0.0, 0.0), TargetAtStart, r"target \(0.0000, 0.0000\) m is at the start"),
    ((0.0005, -0.0005, 0.3), TargetAtStart, "closer than 1 mm"),
    ((0.0, 1.0, 0.5), SingularPath, r"abeam: Rx_f = 0.000 m .* Rpsi_f = 28.6 deg: no single smooth path"),
    ((-0.02, 1.0, 0.0), SingularPath, "arc ends at -177.7 deg"),
    ((1.0, 1.0, math.radians(100)), UnreachableHeading, "Rpsi_f = 100.0 deg"),
    ((math.nan, 1.0), ValueError, "rx_f = nan"),
    ((1.0, 1.0, math.inf), ValueError, "rpsi_f = inf"),
])
def test_plan_path_errors_name_the_values(args, exc, text):
    with pytest.raises(exc, match=text):
        plan_local_path(*args)
    assert issubclass(exc, ValueError)


def _ahead(start, rx, ry):
    """The map point at (rx, ry) in the frame {R} of start."""
    x0, y0, yaw = start
    return x0 + rx * math.cos(yaw) - ry * math.sin(yaw), y0 + rx * math.sin(yaw) + ry * math.cos(yaw)


@pytest.mark.parametrize("start,r_target,rpsi_f,kind", [
    ((2.0, -1.0, 0.4), (1.3, 1.0), -0.4, Cubic),      # forwards, ends along the map's x
    ((0.5, 0.5, 0.0), (1.0, -0.7), -1.2, Cubic),      # forwards, ends heading right
    ((1.0, 1.0, 1.0), (-0.9, 0.4), 0.5, Cubic),       # behind left: backwards
    ((1.0, 1.0, -2.0), (-1.2, -0.8), -0.3, Cubic),    # behind right: backwards
    ((0.0, 0.0, 0.0), (0.0, 1.0), None, Arc),         # abeam left: the semicircle
    ((1.0, 2.0, -0.7), (0.0, -0.8), None, Arc),       # abeam right
    ((0.0, 0.0, 0.3), (0.03, 0.6), None, Arc),        # near abeam ahead
    ((0.0, 0.0, 0.0), (-0.03, -0.7), None, Arc),      # near abeam behind: backwards
])
def test_cubic_and_arc_wheel_setpoints_reproduce_the_path_by_dead_reckoning(start, r_target, rpsi_f, kind):
    """Dead reckoning (eq. 4-13 ... 4-15) of the planned wheel angles lands on every waypoint, backwards too."""
    target = _ahead(start, *r_target)
    p = plan_local_path(*to_robot_frame(start, target), rpsi_f)
    assert isinstance(p, kind) and p.direction == (-1.0 if r_target[0] < 0 else 1.0)
    w, s = waypoints(p, 5.0, 0.01)
    sp = wheel_setpoints(p, s, 0.1, 0.4)
    dr = DeadReckoning(0.1, 0.4, start)
    dr.update(0.0, 0.0)
    tol = 1e-9 if kind is Arc else 2e-4          # an arc is exactly what dead reckoning integrates
    for (left, right), want in zip(sp, to_map_frame(start, w), strict=True):
        dr.update(left, right)
        assert (dr.x, dr.y) == pytest.approx(want[:2], abs=tol)
        assert math.remainder(dr.yaw - want[2], math.tau) == pytest.approx(0.0, abs=tol)
    assert (dr.x, dr.y) == pytest.approx(target, abs=min(tol, 1e-4))
    final_yaw = start[2] + (p.turn if kind is Arc else rpsi_f)
    assert math.remainder(dr.yaw - final_yaw, math.tau) == pytest.approx(0.0, abs=1e-9)
    travel = np.diff(sp.sum(axis=1), prepend=0.0) * p.direction
    assert np.all(travel >= 0.0) and np.any(travel > 0.0)      # the wheels' mean never reverses: backwards throughout
