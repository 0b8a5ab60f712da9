"""The local control schemes (thesis 4.3.4): the original inverse-Jacobian scheme (Fig. 4-7), the revised precomputed-set-point scheme (Fig. 4-8), and a Kanayama tracking scheme beyond the thesis.

ROS-free. A segment is planned once when a MOVE is accepted; every control period
`setpoint(k, pose, wheels)` gives the wheel-angle set points (left, right) in rad for the wheel
PID (eq. 4-17), from the period index k = 1 ... n of the segment (k > n: after the segment), the
dead-reckoned pose (map frame) and the encoder wheel angles.

- original (Fig. 4-7): the Cartesian error between waypoint k and the dead-reckoned pose, in the
  robot frame (eq. 5-4), is turned into wheel-angle errors by the inverse Jacobian (eq. 4-16);
  the PID acts on them. After the segment the last waypoint is regulated (a point: thesis 5.2.1
  leaves the orientation uncontrolled).
- revised (Fig. 4-8): the wheel angles of a robot following the plan exactly are precomputed;
  the PID tracks them. No pose feedback: the final pose depends on how the wheels got there.
- tracking: the revised set points plus a correction from Kanayama's tracking law
  (Kanayama et al. 1990) on the dead-reckoned pose error e = (e_x, e_y, e_psi) in the robot frame:
  v = v_r cos e_psi + k_x e_x, w = w_r + v_r k_y e_y + |v_r| k_psi sin e_psi (|v_r| keeps the heading
  term stabilizing when the plan drives backwards); the difference from the
  reference velocities (v_r, w_r) is integrated into a wheel-angle offset added to the revised set
  points. After the segment, with v_r = 0, the along-track error is still corrected by k_x.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rsb_common.geometry import to_robot_frame, wrap_angle

from .dead_reckoning import inverse_increments

SCHEMES = ("original", "revised", "tracking")


@dataclass(frozen=True)
class TrackingGains:
    k_x: float = 2.0          # 1/s, along-track error
    k_y: float = 40.0         # 1/m^2, cross-track error
    k_psi: float = 6.0        # 1/m, heading error


class RevisedSegment:
    """Fig. 4-8: precomputed wheel-angle set points."""

    def __init__(self, start_wheels, increments):
        self.points = np.asarray(start_wheels, dtype=float) + np.asarray(increments, dtype=float)

    @property
    def periods(self) -> int:
        return len(self.points)

    def setpoint(self, k: int, pose, wheels):
        return self.points[min(max(k, 1), self.periods) - 1]


class OriginalSegment:
    """Fig. 4-7: Cartesian error -> inverse Jacobian (eq. 4-16) -> wheel-angle error, every period."""

    def __init__(self, waypoints_map, wheel_radius: float, track_width: float):
        self.waypoints = np.asarray(waypoints_map, dtype=float)
        self.r, self.D = wheel_radius, track_width

    @property
    def periods(self) -> int:
        return len(self.waypoints)

    def setpoint(self, k: int, pose, wheels):
        wx, wy = self.waypoints[min(max(k, 1), self.periods) - 1, :2]
        d_left, d_right = inverse_increments(*to_robot_frame(pose, (wx, wy)), self.r, self.D)
        return np.asarray(wheels, dtype=float) + (d_left, d_right)


class TrackingSegment(RevisedSegment):
    """Revised set points corrected by Kanayama's tracking law on the dead-reckoned pose."""

    def __init__(self, start_wheels, increments, waypoints_map, period: float, wheel_radius: float,
                 track_width: float, gains: TrackingGains | None = None):
        super().__init__(start_wheels, increments)
        self.ref = np.asarray(waypoints_map, dtype=float)
        self.dt, self.r, self.D, self.g = period, wheel_radius, track_width, gains or TrackingGains()
        # reference body velocities of each period, from the planned wheel angles
        rate = np.diff(np.vstack([np.asarray(start_wheels, dtype=float), self.points]), axis=0) / period
        self.v_ref = wheel_radius * (rate[:, 0] + rate[:, 1]) / 2.0
        self.w_ref = wheel_radius * (rate[:, 1] - rate[:, 0]) / track_width
        self.offset = np.zeros(2)

    def setpoint(self, k: int, pose, wheels):
        i = min(max(k, 1), self.periods) - 1
        after = k > self.periods
        v_r, w_r = (0.0, 0.0) if after else (self.v_ref[i], self.w_ref[i])
        if k < 1:                          # the segment starts now: no error yet
            return super().setpoint(k, pose, wheels) + self.offset
        xr, yr, psir = self.ref[i]         # where the plan is now (waypoint k is due at t0 + k period)
        e_x, e_y = to_robot_frame(pose, (xr, yr))
        e_psi = wrap_angle(float(psir - pose[2]))
        g = self.g
        dv = v_r * (math.cos(e_psi) - 1.0) + g.k_x * e_x
        dw = v_r * g.k_y * e_y + abs(v_r) * g.k_psi * math.sin(e_psi)     # |v_r|: driving backwards too
        self.offset += self.dt / self.r * np.array([dv - dw * self.D / 2.0, dv + dw * self.D / 2.0])
        return super().setpoint(k, pose, wheels) + self.offset
