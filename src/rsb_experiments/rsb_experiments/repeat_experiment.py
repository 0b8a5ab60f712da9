"""The thesis's repeated-move experiment (chapter 6.2.2): 1 m forward and 1 m left in 5 s, N runs, error statistics; and the calibration of the odometry error model against it.

ROS-free. The runs are rows of one vectorized plant in the harness, each with its own
LocalController, so every run uses the same code as the nodes. Errors are the final position
minus the target: external from the plant's true pose, on-board from the controller's dead
reckoning. Statistics as the thesis fits them: a bivariate normal of the error vectors
(correlation, major-axis angle) and a Gamma distribution of the magnitudes (shape r, location 0).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy import optimize, stats

from rsb_barrel.command_check import command_record
from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_common import time_law
from rsb_msgs.msg import BarrelCommand
from rsb_sim.dynamics import OdometryErrors, PlantParams

from .harness import Harness

TARGET = (1.0, 1.0)          # in the start frame {R}: 1 m forward, 1 m left
DURATION = 5.0               # s
SETTLE = 1.0                 # s after the segment before the final pose is read
# Each scheme's time law unless one is asked for: the thesis's schemes with its cubic (eq. 4-8), ours with the
# trapezoid it is meant for (rsb_common.time_law).
SCHEME_LAW = {"original": time_law.CUBIC, "revised": time_law.CUBIC, "tracking": time_law.TRAPEZOID}

# Chapter 6.2.2, Fig. 6-3, 6-4 (errors in metres).
THESIS = {
    "onboard": {"mean_m": 0.042, "var_m2": 1.48e-4, "gamma_shape": 6.1},
    "external": {"mean_m": 0.102, "var_m2": 9.6e-4, "gamma_shape": 5.3},
    "rho": 0.88, "major_axis_deg": 54.0, "final_heading_deg": 63.0,
}


def run_repeats(runs: int, errors: OdometryErrors, params: PlantParams = PlantParams(),
                controller=ControllerConfig, each_period=None, scheme: str = "revised", law: int | None = None) -> dict:
    """`runs` independent repeats with the given control scheme and time law (default: SCHEME_LAW); returns true
    and on-board final poses (runs, 3) and each run's time with an H-bridge output saturated (s)."""
    law = SCHEME_LAW[scheme] if law is None else law
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    cfgs = [controller(barrel_id=1, scheme=scheme) for _ in range(runs)]
    h = Harness([(0.0, 0.0, 0.0)] * runs, [LocalController(c) for c in cfgs], params, errors)
    h.run(0.1)
    for ctl in h.controllers:
        verdict = ctl.on_command(h.t, command_record(1, 1, BarrelCommand.MODE_MOVE, (0.0, 0.0, 0.0), (*TARGET, 0.0), DURATION,
                                                     law=law))
        if not verdict.accepted:
            raise RuntimeError(f"the move was rejected: {verdict.detail}")
    saturated = np.zeros(runs)

    def tick(harness):
        nonlocal saturated
        saturated += harness.plant.saturated.any(axis=1) * harness.control_period
        if each_period is not None:
            each_period(harness)

    h.run(DURATION + SETTLE, each_period=tick)
    return {"true": h.plant.pose.copy(), "onboard": np.array([c.odom.pose for c in h.controllers]),
            "saturated_s": saturated}


def magnitude_stats(err: np.ndarray) -> dict:
    mags = np.hypot(err[:, 0], err[:, 1])
    if mags.std() < 1e-9 * max(mags.mean(), 1e-9):   # identical runs: a point mass, infinite shape
        return {"mean_m": float(mags.mean()), "var_m2": 0.0, "gamma_shape": math.inf}
    shape, _, _ = stats.gamma.fit(mags, floc=0.0)
    return {"mean_m": float(mags.mean()), "var_m2": float(mags.var(ddof=1)), "gamma_shape": float(shape)}


def error_stats(true_xy: np.ndarray, onboard_xy: np.ndarray) -> dict:
    """The thesis's figures of a set of final positions (map frame, start at the origin heading +x)."""
    ext = true_xy[:, :2] - np.array(TARGET)
    onb = onboard_xy[:, :2] - np.array(TARGET)
    cov = np.cov(ext.T)
    evals, evecs = np.linalg.eigh(cov)
    major = evecs[:, np.argmax(evals)]
    angle = math.degrees(math.atan2(major[1], major[0])) % 180.0
    return {"onboard": magnitude_stats(onb), "external": magnitude_stats(ext),
            "mu_x_m": float(ext[:, 0].mean()), "mu_y_m": float(ext[:, 1].mean()),
            "sigma_x_m": float(ext[:, 0].std(ddof=1)), "sigma_y_m": float(ext[:, 1].std(ddof=1)),
            "rho": float(np.corrcoef(ext.T)[0, 1]), "major_axis_deg": angle,
            "final_heading_deg": math.degrees(math.atan(2.0 * TARGET[1] / TARGET[0]))}


# (where, name, lower bound, upper bound) of each calibrated source; the bounds are what a real robot of
# this kind can plausibly have, so a fit cannot buy a figure with nonsense. A fit starts from the robot it
# is given (the odometry experiment gives sim.yaml's: a fit within the old 3 N m bound, then with 6 N m,
# tau_c 4.5, then set by hand from a grid around it; README, "Measured figures"); differential evolution
# keeps its start if nothing fits better.
CALIBRATED = (
    ("plant", "coulomb", 0.3, 6.0),                  # N m: not identifiable from the linear root locus; the thesis's
                                                      # motors have "a high gear ratio", not easily moved unpowered
    ("plant", "backlash_left", 0.0, 0.15),           # rad: the thesis blames backlash (6.2.1)
    ("plant", "backlash_right", 0.0, 0.15),
    ("errors", "coulomb_std", 0.0, 0.3),
    ("errors", "vcc_std", 0.0, 0.5),                  # V: a 12 V lead-acid battery over 100 runs
    ("errors", "radius_scale", -0.08, 0.08),
    ("errors", "radius_scale_std", 0.0, 0.03),
    ("errors", "track_error", -0.05, 0.05),
    ("errors", "slip_per_metre", 0.0, 0.02),
    ("errors", "creep", -0.08, 0.08),                 # skid along the path or drag
    ("errors", "creep_std", 0.0, 0.08),
    ("errors", "coulomb_common_std", 0.0, 0.2),       # surface, grease temperature: both wheels alike
)


def _figures(s: dict) -> np.ndarray:
    """Misfit of each figure: log ratios for the means and shapes (a shape of 50 against 6 must not
    swamp the rest), plain differences for the correlation and the axis."""
    th = THESIS

    def ratio(ours, thesis, weight=1.0):
        return weight * math.log(max(min(ours, 1e3), 1e-6) / thesis)
    return np.array([ratio(s["onboard"]["mean_m"], th["onboard"]["mean_m"]),
                     ratio(s["onboard"]["gamma_shape"], th["onboard"]["gamma_shape"], 0.25),
                     ratio(s["external"]["mean_m"], th["external"]["mean_m"]),
                     ratio(s["external"]["gamma_shape"], th["external"]["gamma_shape"], 0.5),
                     2.0 * (s["rho"] - th["rho"]),
                     (s["major_axis_deg"] - th["major_axis_deg"]) / 30.0])


def with_sources(x, params: PlantParams, errors: OdometryErrors):
    """PlantParams and OdometryErrors with the calibrated sources set to x."""
    plant = {n: float(v) for (where, n, *_), v in zip(CALIBRATED, x, strict=False) if where == "plant"}
    errs = {n: float(v) for (where, n, *_), v in zip(CALIBRATED, x, strict=False) if where == "errors"}
    return replace(params, **plant), replace(errors, **errs)


def calibrate(runs: int = 100, seed: int = 7, params: PlantParams = PlantParams(), generations: int = 20,
              coulomb_max: float | None = None, start: OdometryErrors = OdometryErrors()):
    """Fit backlash and the error sources so the repeats match the thesis's figures (on-board and external
    mean and Gamma shape, correlation, major axis), within plausible bounds, starting from the sources' values
    in params and start (clipped to the bounds). The objective is not smooth (integer PID, backlash), so
    differential evolution; common random numbers (one seed) make it deterministic. coulomb_max replaces the
    Coulomb friction's upper bound (N m). Returns (PlantParams, OdometryErrors, report)."""
    base = OdometryErrors(seed=seed)
    bounds = [(lo, hi) for _, _, lo, hi in CALIBRATED]
    if coulomb_max is not None:
        if not 0.3 < coulomb_max <= 10.0:
            raise ValueError(f"the Coulomb friction's upper bound must be in (0.3, 10] N m, got {coulomb_max}")
        bounds = [(lo, coulomb_max) if n == "coulomb" else (lo, hi) for _, n, lo, hi in CALIBRATED]
    x0 = [min(max(getattr(params if where == "plant" else start, n), lo), hi)
          for (where, n, *_), (lo, hi) in zip(CALIBRATED, bounds, strict=True)]

    def cost(x):
        plant, errors = with_sources(x, params, base)
        r = run_repeats(runs, errors, plant)
        v = np.nan_to_num(_figures(error_stats(r["true"], r["onboard"])), nan=10.0)   # rho of identical runs
        return float(v @ v)

    fit = optimize.differential_evolution(cost, bounds, popsize=6, maxiter=generations,
                                          seed=seed, polish=False, tol=1e-3, x0=x0)
    p, e = with_sources(fit.x, params, base)
    r = run_repeats(runs, e, p)
    return p, e, {"stats": error_stats(r["true"], r["onboard"]), "evaluations": int(fit.nfev), "cost": float(fit.fun),
                  "saturated_s_mean": float(r["saturated_s"].mean()),
                  "sources": {n: float(v) for (_, n, *_), v in zip(CALIBRATED, fit.x, strict=False)}}
