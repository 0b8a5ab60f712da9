"""The lead as a vehicle (issue 13): a kinematic car crawling along the road shoulder from station to station on a trapezoidal speed profile, and the seeded error model of its own localization.

Map frame REP-103: x along the road, y to the left, yaw counter-clockwise from +x. The vehicle
keeps y and yaw of its start pose (yaw 0 or pi: along the shoulder line y = const) and moves x
only, forwards or backwards along its heading. `drive_to(x_goal)` plans, from rest, the
time-optimal profile under max_speed and max_accel: accelerate at max_accel, cruise at
max_speed, brake at max_accel (a triangle, peak sqrt(a d), when d < max_speed^2 / max_accel).
`step(dt)` evaluates that profile in closed form at the accumulated time (compensated sum), so the
pose does not depend on the step size; `profile_time` is its duration, for the station planner.
The laser (SICK LMS200) sits at a mount pose in the body frame, by default at the origin looking
left across the road (yaw +pi/2).

Localization error (`PoseSource`): reported pose = true pose + drift + white noise, where

* white: GNSS position noise, independent N(0, gnss_sigma^2) on x and y each fix (0.5 m default,
  an uncorrected single-frequency receiver with SBAS; standalone GPS is 1-3 m, RTK 0.02 m =
  `RTK_GNSS_SIGMA`), and yaw noise N(0, yaw_sigma^2) (0.5 deg default, a GNSS dual-antenna or
  good IMU heading);
* the base's twist (`measure_twist`): its wheel speed, the true speed times (1 + k) with
  k ~ N(0, speed_scale_sigma^2) drawn once per source, plus N(0, speed_sigma^2) white noise per
  reading, and its gyro's yaw rate plus N(0, yaw_rate_sigma^2), from a stream of their own
  (spawned: the pose's sequence is the same with or without them);
* drift, driven by odometry over the displacement between successive `measure` calls (distance
  h each, travelled along the unit direction u, n = u turned +90 deg):
  - along-track scale error: a relative error s ~ N(0, scale_error_sigma^2) drawn once per source
    (wheel radius under load, tyre pressure; 1 % default) adds s h u, so it grows as s times the
    distance (1 m after 100 m at 1 %) and cancels when the vehicle drives back;
  - heading bias b, a random walk in distance, b(0) = 0, Var b = heading_walk^2 d (heading_walk
    0.001 rad/sqrt(m) default: 0.57 deg after 100 m); it enters the reported yaw and, small-angle,
    the cross-track error: it adds (integral of b over h) n, sampled exactly (the end points plus
    the Brownian-bridge integral, variance heading_walk^2 h^3 / 12), so the law of the drift does
    not depend on how often `measure` is called; after d metres one way the cross-track error has
    standard deviation heading_walk sqrt(d^3 / 3) (0.58 m after 100 m).

The two parts are added, not fused: nothing bounds the drift (no filter pulls it back to the
GNSS), which is pessimistic over long drives, and the GNSS part is white (real GNSS error is
correlated over minutes, so averaging fixes at a station shrinks the white part here more than it
would in the field). `covariance` is the white part, `covariance_at(d)` adds the drift after d
metres of straight travel in one direction. The same seed (or the same Generator state) and the
same calls give the same sequence.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rsb_common.geometry import to_map_frame, wrap_angle
from rsb_common.lead_motion import _finite, _plan, profile_time  # noqa: F401  (profile_time: part of this API)
from rsb_common.scenario import LeadSpec, PoseNoiseSpec

RTK_GNSS_SIGMA = 0.02        # m, 1 sigma per axis of an RTK fix (for PoseNoiseParams(gnss_sigma=...))
ALIGN_TOLERANCE = 1e-6       # rad: a start yaw within this of 0 or pi lies along the shoulder line


def _finite_pose(value, name: str) -> tuple[float, float, float]:
    """(x, y, yaw) as floats, or ValueError naming the input."""
    try:
        x, y, yaw = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (x m, y m, yaw rad), got {value!r}") from None
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x, y, yaw


@dataclass(frozen=True)
class LeadVehicleParams:
    """Limits of the lead vehicle and where its laser sits on it."""
    max_speed: float = LeadSpec.max_speed                    # m/s, a slow crawl along the shoulder
    max_accel: float = LeadSpec.max_accel                    # m/s^2, acceleration and braking
    laser_mount: tuple[float, float, float] = LeadSpec.laser_mount   # (x m, y m, yaw rad) in the body frame: looking left

    @classmethod
    def from_spec(cls, spec: LeadSpec) -> LeadVehicleParams:
        """The scenario's `lead` block (rsb_common.scenario.LeadSpec, where the defaults are documented)."""
        return cls(max_speed=spec.max_speed, max_accel=spec.max_accel, laser_mount=spec.laser_mount)

    def __post_init__(self):
        problems = [f"{name} must be a finite number > 0, got {getattr(self, name)!r}"
                    for name in ("max_speed", "max_accel")
                    if not (_finite(getattr(self, name)) and getattr(self, name) > 0)]
        mount = self.laser_mount
        try:
            ok = len(mount) == 3 and all(_finite(v) for v in mount)
        except TypeError:
            ok = False
        if ok:
            object.__setattr__(self, "laser_mount", tuple(float(v) for v in mount))
        else:
            problems.append(f"laser_mount must be three finite numbers (x m, y m, yaw rad), got {mount!r}")
        if problems:
            raise ValueError("LeadVehicleParams: " + "; ".join(problems))


@dataclass(frozen=True)
class _Move:
    """A move from x_start to x_end: from speed v0 at max_accel to vp, cruise, brake at max_accel to rest at T."""
    x_start: float
    x_end: float
    sign: float        # +1 towards +x, -1 towards -x
    v0: float          # m/s, speed magnitude at t = 0
    vp: float          # m/s, cruise (peak) speed magnitude
    accel: float
    t1: float          # s, end of the acceleration
    t2: float          # s, start of the braking
    duration: float
    distance: float

    def at(self, t: float) -> tuple[float, float]:
        """(x, signed speed) at t seconds into the move."""
        a = self.accel
        if t >= self.duration:
            return self.x_end, 0.0
        if t < self.t1:
            s, v = self.v0 * t + 0.5 * a * t * t, self.v0 + a * t
        elif t < self.t2:
            s, v = 0.5 * (self.v0 + self.vp) * self.t1 + self.vp * (t - self.t1), self.vp
        else:
            left = self.duration - t
            s, v = self.distance - 0.5 * a * left * left, a * left
        return self.x_start + self.sign * s, self.sign * v


class LeadVehicle:
    """Kinematic lead vehicle on the shoulder line y = const, driven from station to station by drive_to and step."""

    def __init__(self, params: LeadVehicleParams, pose0):
        x, y, yaw = _finite_pose(pose0, "pose0")
        yaw = wrap_angle(yaw)
        if abs(math.sin(yaw)) > ALIGN_TOLERANCE:
            raise ValueError(f"pose0 yaw must lie along the shoulder line (0 or pi rad), got {yaw!r} rad")
        self.params = params
        self._x, self._y, self._yaw = x, y, yaw
        self._forward = 1.0 if math.cos(yaw) > 0 else -1.0    # +x is ahead (yaw 0) or behind (yaw pi)
        self._speed = 0.0                                    # signed along +x
        self._move: _Move | None = None
        self._t = 0.0                                        # s into the move, compensated (Kahan) sum of the steps
        self._carry = 0.0

    def _start(self, move: _Move) -> float:
        self._move, self._t, self._carry = move, 0.0, 0.0
        if move.duration <= 0.0:
            self._finish()
        return move.duration

    def _finish(self) -> None:
        self._x, self._speed, self._move = self._move.x_end, 0.0, None

    def drive_to(self, x_goal: float) -> float:
        """Plan the rest-to-rest move to x_goal (m) along the shoulder line; returns its duration (s)."""
        if not _finite(x_goal):
            raise ValueError(f"x_goal must be a finite number (m), got {x_goal!r}")
        if not self.arrived:
            raise RuntimeError(f"drive_to({x_goal!r}) while moving at {self._speed:.3f} m/s: wait for arrived or stop() first")
        x_goal, p = float(x_goal), self.params
        distance = abs(x_goal - self._x)
        vp, t1, t2, duration = _plan(distance, p.max_speed, p.max_accel)
        return self._start(_Move(self._x, x_goal, 1.0 if x_goal >= self._x else -1.0, 0.0, vp, p.max_accel,
                                 t1, t2, duration, distance))

    def retarget(self, x_goal: float) -> float:
        """Move the goal of the drive under way on to x_goal (m), from the current speed: accelerate again if there is
        room, cruise, brake at max_accel to rest there; at rest, drive_to. Returns the time left (s). ValueError if
        x_goal is not ahead of where braking now would stop the vehicle, in its direction of travel."""
        if not _finite(x_goal):
            raise ValueError(f"x_goal must be a finite number (m), got {x_goal!r}")
        if self.arrived:
            return self.drive_to(x_goal)
        p, v, sign = self.params, abs(self._speed), self._move.sign
        a = p.max_accel
        distance = sign * (float(x_goal) - self._x)
        if distance < v * v / (2.0 * a) - 1e-9:
            raise ValueError(f"retarget({x_goal!r}): at {v:.3f} m/s towards {'+' if sign > 0 else '-'}x the vehicle "
                             f"stops at the earliest {self._x + sign * v * v / (2.0 * a):.3f} m")
        vp = min(p.max_speed, math.sqrt(max(a * distance + 0.5 * v * v, v * v)))
        t1 = (vp - v) / a
        cruise = max(0.0, (distance - (vp * vp - v * v) / (2.0 * a) - vp * vp / (2.0 * a)) / vp) if vp > 0 else 0.0
        duration = t1 + cruise + vp / a
        return self._start(_Move(self._x, float(x_goal), sign, v, vp, a, t1, t1 + cruise, duration, distance))

    def stop(self) -> float:
        """Brake at max_accel to rest from the current speed (the goal is dropped); returns the braking time (s)."""
        if self.arrived:
            return 0.0
        a, v = self.params.max_accel, abs(self._speed)
        distance, sign = v * v / (2.0 * a), math.copysign(1.0, self._speed)
        return self._start(_Move(self._x, self._x + sign * distance, sign, v, v, a, 0.0, 0.0, v / a, distance))

    def step(self, dt: float) -> None:
        """Advance dt seconds along the profile (exactly: the pose is the profile at the summed time)."""
        if not (_finite(dt) and dt >= 0):
            raise ValueError(f"dt must be a finite number >= 0 s, got {dt!r}")
        if self._move is None:
            return
        y = dt - self._carry
        t = self._t + y
        self._carry, self._t = (t - self._t) - y, t
        if self._t >= self._move.duration:
            self._finish()
        else:
            self._x, self._speed = self._move.at(self._t)

    @property
    def arrived(self) -> bool:
        """At rest with no move left (true before the first drive_to)."""
        return self._move is None

    @property
    def goal(self) -> float | None:
        """x (m) the current move ends at, None at rest."""
        return None if self._move is None else self._move.x_end

    @property
    def time_remaining(self) -> float:
        """Seconds left of the current move (0 at rest)."""
        return 0.0 if self._move is None else max(self._move.duration - self._t, 0.0)

    @property
    def speed(self) -> float:
        """Signed speed (m/s) along the vehicle's heading: negative when reversing."""
        return self._forward * self._speed

    @property
    def true_pose(self) -> tuple[float, float, float]:
        """(x m, y m, yaw rad) of the vehicle in the map frame."""
        return self._x, self._y, self._yaw

    @property
    def laser_pose(self) -> tuple[float, float, float]:
        """(x m, y m, yaw rad) of the laser in the map frame: the mount composed with the true pose."""
        x, y, yaw = to_map_frame(self.true_pose, [self.params.laser_mount])[0]
        return float(x), float(y), float(yaw)


@dataclass(frozen=True)
class PoseNoiseParams:
    """The lead's localization error (module docstring): GNSS white noise, yaw noise, odometry scale error, heading walk."""
    gnss_sigma: float = PoseNoiseSpec.gnss_sigma                # m, 1 sigma per axis (RTK: RTK_GNSS_SIGMA)
    yaw_sigma: float = PoseNoiseSpec.yaw_sigma                  # rad, 1 sigma
    scale_error_sigma: float = PoseNoiseSpec.scale_error_sigma  # relative, 1 sigma, drawn once per source
    heading_walk: float = PoseNoiseSpec.heading_walk            # rad per sqrt(m) of travel
    speed_sigma: float = PoseNoiseSpec.speed_sigma              # m/s, 1 sigma of the wheel speed per fix
    speed_scale_sigma: float = PoseNoiseSpec.speed_scale_sigma  # relative, 1 sigma, drawn once per source
    yaw_rate_sigma: float = PoseNoiseSpec.yaw_rate_sigma        # rad/s, 1 sigma of the gyro per fix

    @classmethod
    def from_spec(cls, spec: PoseNoiseSpec) -> PoseNoiseParams:
        """The scenario's `lead.pose_noise` block."""
        return cls(gnss_sigma=spec.gnss_sigma, yaw_sigma=spec.yaw_sigma, scale_error_sigma=spec.scale_error_sigma,
                   heading_walk=spec.heading_walk, speed_sigma=spec.speed_sigma,
                   speed_scale_sigma=spec.speed_scale_sigma, yaw_rate_sigma=spec.yaw_rate_sigma)

    def __post_init__(self):
        problems = [f"{name} must be a finite number >= 0, got {getattr(self, name)!r}"
                    for name in ("gnss_sigma", "yaw_sigma", "scale_error_sigma", "heading_walk", "speed_sigma",
                                 "speed_scale_sigma", "yaw_rate_sigma")
                    if not (_finite(getattr(self, name)) and getattr(self, name) >= 0)]
        if problems:
            raise ValueError("PoseNoiseParams: " + "; ".join(problems))


class PoseSource:
    """Seeded model of the lead's localization: measure(true_pose) returns true pose + odometry drift + white noise."""

    def __init__(self, params: PoseNoiseParams, seed):
        if isinstance(seed, np.random.Generator):
            self.rng = seed
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
            self.rng = np.random.default_rng(int(seed))
        else:
            raise ValueError(f"seed must be an integer >= 0 or a numpy Generator, got {seed!r}")
        self.params = params
        self.scale_error = float(params.scale_error_sigma * self.rng.standard_normal())
        self.heading_bias = 0.0                      # rad, b of the module docstring
        self._drift_xy = np.zeros(2)
        self._last_xy: np.ndarray | None = None
        # the wheel speed draws from its own stream (spawned: the pose's sequence is the same with or without it)
        self._speed_rng = self.rng.spawn(1)[0]
        self.speed_scale_error = float(params.speed_scale_sigma * self._speed_rng.standard_normal())

    @property
    def drift(self) -> tuple[float, float, float]:
        """The current slowly varying error (dx m, dy m, dyaw rad), without the white noise."""
        return float(self._drift_xy[0]), float(self._drift_xy[1]), self.heading_bias

    def measure(self, true_pose) -> tuple[float, float, float]:
        """Reported (x m, y m, yaw rad) for the true pose; the drift advances over the displacement since the last call."""
        x, y, yaw = _finite_pose(true_pose, "true_pose")
        p = self.params
        z = self.rng.standard_normal(5)              # always five draws: the sequence does not depend on the motion
        xy = np.array([x, y])
        if self._last_xy is not None:
            step = xy - self._last_xy
            h = math.hypot(*step)
            if h > 0.0:
                u = step / h
                b0 = self.heading_bias
                b1 = b0 + p.heading_walk * math.sqrt(h) * z[0]
                integral = 0.5 * h * (b0 + b1) + p.heading_walk * math.sqrt(h ** 3 / 12.0) * z[1]
                self._drift_xy += self.scale_error * h * u + integral * np.array([-u[1], u[0]])
                self.heading_bias = b1
        self._last_xy = xy
        return (x + self._drift_xy[0] + p.gnss_sigma * z[2],
                y + self._drift_xy[1] + p.gnss_sigma * z[3],
                wrap_angle(yaw + self.heading_bias + p.yaw_sigma * z[4]))

    def measure_twist(self, true_speed: float, true_yaw_rate: float = 0.0) -> tuple[float, float]:
        """The base's (wheel speed m/s signed as given, gyro yaw rate rad/s): the speed times (1 + its scale error)
        plus white noise, the yaw rate plus white noise."""
        for name, v in (("true_speed", true_speed), ("true_yaw_rate", true_yaw_rate)):
            if not _finite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        z = self._speed_rng.standard_normal(2)
        p = self.params
        return (float(true_speed) * (1.0 + self.speed_scale_error) + p.speed_sigma * float(z[0]),
                float(true_yaw_rate) + p.yaw_rate_sigma * float(z[1]))

    @property
    def twist_variances(self) -> tuple[float, float]:
        """The nominal variances of measure_twist's (speed, yaw rate): their white parts."""
        return self.params.speed_sigma ** 2, self.params.yaw_rate_sigma ** 2

    @property
    def covariance(self) -> np.ndarray:
        """Nominal 3x3 covariance of (x, y, yaw) per fix: the white part, diag(gnss^2, gnss^2, yaw^2)."""
        p = self.params
        return np.diag([p.gnss_sigma ** 2, p.gnss_sigma ** 2, p.yaw_sigma ** 2])

    def covariance_at(self, distance: float, heading: float = 0.0) -> np.ndarray:
        """3x3 covariance of (x, y, yaw) after distance (m) of straight travel along heading (rad): white part plus drift."""
        if not (_finite(distance) and distance >= 0):
            raise ValueError(f"distance must be a finite number >= 0 m, got {distance!r}")
        if not _finite(heading):
            raise ValueError(f"heading must be a finite number (rad), got {heading!r}")
        p, d = self.params, float(distance)
        w2 = p.heading_walk ** 2
        body = np.array([[(p.scale_error_sigma * d) ** 2, 0.0, 0.0],    # along, cross, yaw
                         [0.0, w2 * d ** 3 / 3.0, w2 * d ** 2 / 2.0],
                         [0.0, w2 * d ** 2 / 2.0, w2 * d]])
        c, s = math.cos(heading), math.sin(heading)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return rot @ body @ rot.T + self.covariance
