"""The lead's own pose while it drives (issue 13; a constant-velocity Kalman filter per axis over its pose fixes), ROS-free.

The lead reads every scan with its laser's pose at the scan's instant. Its pose source (GNSS/INS)
gives fixes at 10 Hz with white noise; between fixes, and at speed, the newest fix is up to a
period old (10 cm at 2 m/s). Each axis of (x, y, yaw) is filtered on its own with the state
(value, rate) under a white-acceleration model (Bar-Shalom, "Estimation with Applications to
Tracking", 6.2.2): process noise spectral density accel_sigma^2 * period, measurement variance the
fix's covariance diagonal; measured rates (the base's wheel speed and gyro, `update_rates`)
update the rates as scalar measurements. The along-track accel_sigma is the lead's max_accel (it brakes and
accelerates at that); across the track and in yaw the lead drives its line (small values).
`pose_at(t)` predicts the state to t without updating it.
"""
from __future__ import annotations

import math

import numpy as np

from rsb_common.geometry import wrap_angle


class LeadPoseFilter:
    def __init__(self, accel_sigma: tuple, period: float = 0.1):
        """accel_sigma: (x m/s^2, y m/s^2, yaw rad/s^2), the white acceleration of each axis; period: s between the
        pose source's fixes (scales the process noise into a spectral density)."""
        sig = np.asarray(accel_sigma, dtype=float).reshape(-1)
        if sig.shape != (3,) or not np.all(np.isfinite(sig)) or np.any(sig <= 0):
            raise ValueError(f"accel_sigma must be three finite numbers > 0 (x, y, yaw), got {accel_sigma!r}")
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a finite number > 0 s, got {period!r}")
        self.q = sig ** 2 * float(period)        # spectral density of each axis' acceleration
        self.t = None                            # time of the state
        self.x = np.zeros((3, 2))                # per axis (value, rate)
        self.p = np.zeros((3, 2, 2))             # per axis 2x2 covariance

    def _predicted(self, t: float):
        dt = t - self.t
        f = np.array([[1.0, dt], [0.0, 1.0]])
        qd = np.array([[dt ** 3 / 3.0, dt ** 2 / 2.0], [dt ** 2 / 2.0, dt]])
        x = self.x @ f.T
        p = np.einsum("ij,ajk,lk->ail", f, self.p, f) + self.q[:, None, None] * qd
        return x, p

    def update(self, t: float, pose, covariance) -> None:
        """A fix (x, y, yaw) at time t with its 3x3 covariance (its diagonal is used). A fix older than the state
        is ignored."""
        z = np.asarray(pose, dtype=float)
        r = np.diag(np.asarray(covariance, dtype=float)).copy()
        if z.shape != (3,) or not np.all(np.isfinite(z)) or not np.all(np.isfinite(r)):
            raise ValueError(f"pose and covariance must be finite (x, y, yaw) and 3x3, got {pose!r}")
        r = np.maximum(r, 1e-12)
        if self.t is None:
            self.t = float(t)
            self.x[:, 0], self.x[:, 1] = z, 0.0
            self.p[:] = 0.0
            self.p[:, 0, 0], self.p[:, 1, 1] = r, 4.0        # rate unknown: up to 2 m/s (rad/s) at one sigma
            return
        if t < self.t:
            return
        self.x, self.p = self._predicted(float(t))
        self.t = float(t)
        for axis in range(3):
            innov = z[axis] - self.x[axis, 0]
            self._scalar(axis, 0, wrap_angle(innov) if axis == 2 else innov, r[axis])
        self.x[2, 0] = wrap_angle(self.x[2, 0])

    def update_rates(self, t: float, rates, rate_variances) -> None:
        """Measured rates of the axes at time t (m/s, m/s, rad/s; NaN: not measured) with their variances, on their own
        (the base's twist arrives on a topic of its own, stamped as its pose). Ignored before the first fix or when
        older than the state."""
        rz = np.asarray(rates, dtype=float).reshape(3)
        rr = np.asarray(rate_variances, dtype=float).reshape(3)
        if self.t is None or t < self.t:
            return
        self.x, self.p = self._predicted(float(t))
        self.t = float(t)
        for axis in range(3):
            if np.isfinite(rz[axis]) and np.isfinite(rr[axis]):
                self._scalar(axis, 1, rz[axis] - self.x[axis, 1], max(rr[axis], 1e-12))

    def _scalar(self, axis: int, j: int, innov: float, var: float) -> None:
        """The Kalman update of one axis by a measurement of its state component j (0 value, 1 rate)."""
        p = self.p[axis]
        k = p[:, j] / (p[j, j] + var)
        self.x[axis] += k * innov
        self.p[axis] = p - np.outer(k, p[j, :])

    def pose_at(self, t: float) -> tuple | None:
        """(x, y, yaw) predicted to time t (or the state's own at an earlier t); None before the first fix."""
        if self.t is None:
            return None
        x, _ = self._predicted(max(float(t), self.t))
        return float(x[0, 0]), float(x[1, 0]), float(wrap_angle(x[2, 0]))

    def covariance_at(self, t: float) -> np.ndarray:
        """The 3x3 (diagonal) covariance of pose_at(t)."""
        if self.t is None:
            return np.full((3, 3), np.nan)
        _, p = self._predicted(max(float(t), self.t))
        return np.diag(p[:, 0, 0])
