"""The thesis's single-move test (chapter 6.2.1, Fig. 6-1 and 6-2): 1 m forward and 1 m left in 5 s, desired against actual wheel angles and paths.

ROS-free; the same harness, plant and LocalController as the repeated experiment and the nodes.
Desired wheel angles and path are those of a robot following the plan exactly (the revised
scheme's set points, Fig. 4-8), whatever scheme runs.
"""
from __future__ import annotations

import numpy as np

from rsb_barrel.command_check import command_record
from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_barrel.trajectory import waypoints, wheel_setpoints
from rsb_common import time_law
from rsb_common.paths import plan_local_path
from rsb_msgs.msg import BarrelCommand
from rsb_sim.dynamics import OdometryErrors, PlantParams

from .harness import Harness
from .repeat_experiment import DURATION, SCHEME_LAW, SETTLE, TARGET


def run_response(errors: OdometryErrors, params: PlantParams = PlantParams(), cfg: ControllerConfig | None = None,
                 start_delay: float = 0.1, law: int | None = None) -> dict:
    """One move under the time law (default: SCHEME_LAW of the scheme); per control period: time, desired and
    actual wheel angles, true and on-board poses."""
    cfg = cfg or ControllerConfig(barrel_id=1)
    scheme = cfg.scheme
    law = SCHEME_LAW[scheme] if law is None else law
    ctl = LocalController(cfg)
    h = Harness([(0.0, 0.0, 0.0)], [ctl], params, errors, control_period=cfg.control_period)
    h.run(start_delay)
    start_angles = h.plant.wheel_angle[0].copy()
    t0 = h.t
    verdict = ctl.on_command(t0, command_record(1, 1, BarrelCommand.MODE_MOVE, (0.0, 0.0, 0.0), (*TARGET, 0.0), DURATION, law=law))
    if not verdict.accepted:
        raise RuntimeError(f"the move was rejected: {verdict.detail}")
    path = plan_local_path(*TARGET)
    points, s = waypoints(path, DURATION, cfg.control_period, law)
    desired = start_angles + wheel_setpoints(path, s, cfg.wheel_radius, cfg.track_width)
    rows = []

    def record(harness):
        rows.append((harness.t - t0, *harness.plant.wheel_angle[0], *harness.plant.pose[0], *ctl.odom.pose,
                     *harness.plant.current[0], harness.plant.saturated[0].any()))

    h.run(DURATION + SETTLE, each_period=record)
    record(h)
    a = np.array(rows)
    k = np.clip(np.rint(a[:, 0] / cfg.control_period).astype(int), 0, len(desired))
    want = np.vstack([start_angles, desired])[k]
    true_end, onboard_end = a[-1, 3:5], a[-1, 6:8]
    return {"t": a[:, 0], "wheel_desired": want, "wheel_actual": a[:, 1:3], "pose_true": a[:, 3:6],
            "pose_onboard": a[:, 6:9], "current": a[:, 9:11], "saturated": a[:, 11].astype(bool),
            "path_desired": np.vstack([[0.0, 0.0, 0.0], points]), "scheme": scheme, "time_law": time_law.NAMES[law],
            "final_error_external_m": float(np.hypot(*(true_end - TARGET))),
            "final_error_onboard_m": float(np.hypot(*(onboard_end - TARGET))),
            "max_wheel_tracking_error_rad": [float(v) for v in np.abs(want - a[:, 1:3]).max(axis=0)],
            "saturated_s": float(a[:, 11].sum() * cfg.control_period)}
