"""Segment time laws (thesis eq. 4-8, and a trapezoid beyond it): the fraction of a segment's path done at fraction tau of its time.

ROS-free, shared by the barrel's local trajectory and the lead's plan, so both see the same motion.
Both laws start and end at rest and reach the whole path exactly at the segment's end.

- cubic (the thesis's eq. 4-8): 3 tau^2 - 2 tau^3. Its peak speed is 1.5 times the mean.
- trapezoid: uniform acceleration over the first ACCEL_FRACTION of the time, cruise, uniform braking
  over the last. Its peak speed is 1 / (1 - f) = 1.11 times the mean at f = 0.1, its acceleration
  1 / (f (1 - f)) = 11.1 times L / T^2 (the cubic's: 6). The drive of the identified plant is bound
  by speed, not acceleration: viscous friction (2.3 N m s/rad at the wheel) and the back-EMF limit of
  the H-bridge current grow with the wheel rate. A lower peak speed keeps the motors out of
  saturation for the same segment (README, "Measured figures").
"""
from __future__ import annotations

import numpy as np

from rsb_msgs.msg import BarrelCommand

CUBIC, TRAPEZOID = BarrelCommand.TIME_LAW_CUBIC, BarrelCommand.TIME_LAW_TRAPEZOID
NAMES = {CUBIC: "cubic", TRAPEZOID: "trapezoid"}
ACCEL_FRACTION = 0.1             # trapezoid: share of the segment time spent accelerating (and braking)


def known() -> str:
    """The laws as 'code name' pairs, for error messages."""
    return ", ".join(f"{c} {n}" for c, n in NAMES.items())


def law_from_name(name: str) -> int:
    """The TIME_LAW_* code of a law's name (a parameter value); ValueError naming the choices."""
    for code, n in NAMES.items():
        if n == name:
            return code
    raise ValueError(f"time law must be one of {', '.join(NAMES.values())}, got {name!r}")


def fraction(law: int, tau):
    """Fraction of the path done at fraction tau (clipped to [0, 1]) of the segment time."""
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    if law == CUBIC:
        return 3.0 * tau**2 - 2.0 * tau**3
    if law == TRAPEZOID:
        f = ACCEL_FRACTION
        v = 1.0 / (1.0 - f)                  # cruise speed, in path lengths per segment time
        a = v / f
        return np.where(tau < f, 0.5 * a * tau**2,
                        np.where(tau <= 1.0 - f, 0.5 * v * f + v * (tau - f), 1.0 - 0.5 * a * (1.0 - tau) ** 2))
    raise ValueError(f"time law {law} unknown (known: {known()})")


def peak_factor(law: int) -> float:
    """The law's peak speed over its mean speed."""
    if law == CUBIC:
        return 1.5
    if law == TRAPEZOID:
        return 1.0 / (1.0 - ACCEL_FRACTION)
    raise ValueError(f"time law {law} unknown (known: {known()})")
