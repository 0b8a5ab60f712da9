"""A full-size closure deployed in one process from a lead that drives the shoulder (issue 13; the chapter-6.3 field test, station by station), without DDS.

The same objects as the field test (field_test.lead_period): the simulator's plant and LMS200,
every barrel's LocalController, the lead's Localizer and Deployment. The lead follows its
stationed plan (rsb_lead.station_plan, the lead standing at each station):

1. It drives to the station. The barrels hold, and the heartbeat keeps them armed.
2. There, a Deployment of that station's barrels runs with the laser at the station. It starts from
   their drop tracks (deployment.dropped_track): the lead set them down itself, so it knows which is
   which and does not identify them. It plans them with the laser there (station_plan.step_scenario),
   and moves, monitors and corrects them as in the field test. The barrels standing elsewhere are
   in its scans, and its gate leaves them out.
3. When that Deployment is done, the lead drives on.

The lead's own pose is taken as true here: the pose source and the landmark correction are not yet
in the loop. The seed draws the laser's noise and how each barrel lands when dropped: up to
DROP_JITTER_M from its spot and DROP_YAW_JITTER off its heading. The lead plans from the nominal
drop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_common.raycast import world_geometry
from rsb_lead.deployment import DONE, FAILED, STOPPED, DeployConfig, Deployment, dropped_track
from rsb_lead.field_metrics import field_figures
from rsb_lead.localization import DetectorParams, Localizer
from rsb_lead.planner import config_for
from rsb_lead.station_plan import plan_with_stations, step_scenario
from rsb_sim.dynamics import OdometryErrors, PlantParams
from rsb_sim.laser import LaserParams

from .field_test import _planner_now, lead_period
from .harness import Harness

DROP_JITTER_M = 0.05                     # m, each axis, uniform: where a dropped barrel lands
DROP_YAW_JITTER = math.radians(3.0)      # rad, uniform: how it is turned
STEP_TIMEOUT_S = 120.0                   # s of sim time a station's deployment may take
SERIAL_CONE_MACHINE_S = 10.0             # s per device (issue 13's yardstick)


@dataclass
class HighwayResult:
    phase: str                    # "done", or the failed step's phase
    reason: str
    time_s: float                 # sim time from the lead's start to the last station's end
    stations: int
    final_errors: dict            # id -> m, true position to target
    min_separation_m: float       # true centres, whole run
    collisions: int               # contacts (true centres < 2 radii), counted as the field test does (field_figures)
    work_area_violations: int     # a barrel centre leaving the work area, likewise

    @property
    def per_device_s(self) -> float:
        return self.time_s / max(1, len(self.final_errors))


def run_highway(scenario, seed: int = 0, plant: PlantParams = PlantParams(), errors: OdometryErrors = OdometryErrors(),
                deploy: DeployConfig = DeployConfig(), controller=ControllerConfig) -> HighwayResult:
    """Deploy the scenario's closure (it has a lead block) station by station in process."""
    plan = plan_with_stations(scenario)
    if not plan.report["ok"]:
        raise ValueError(f"{scenario.source}: the stationed plan is invalid: {'; '.join(plan.report['problems'])}")
    ids, radius = scenario.barrel_ids(), scenario.robot.radius
    rng = np.random.default_rng(seed)
    nominal = {b.id: tuple(b.pose) for b in scenario.barrels}
    landed = [(x + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M), y + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M),
               yaw + rng.uniform(-DROP_YAW_JITTER, DROP_YAW_JITTER)) for x, y, yaw in (nominal[i] for i in ids)]
    ctls = [LocalController(controller(barrel_id=i)) for i in ids]
    h = Harness(landed, ctls, plant, errors)
    lp = LaserParams(resolution_deg=scenario.laser.resolution_deg, max_range=scenario.laser.max_range)
    circles_w, segments = world_geometry(scenario.world.features)
    seq = {i: 0 for i in ids}
    index = {i: k for k, i in enumerate(ids)}
    times, truth = [], []
    phase, reason = DONE, ""

    def advance(seconds: float) -> None:
        for _ in range(round(seconds / h.control_period)):
            h.run(h.control_period)
            times.append(h.t)
            truth.append(h.plant.pose[:, :2].copy())

    for st in plan.steps:
        advance(st.drive_s)                             # the lead drives to the station (the plan's own time)
        targets = {i: plan.targets[i] for i in st.barrels}
        sub = step_scenario(scenario, st.laser_pose, targets)
        dep = Deployment(list(st.barrels), deploy, _planner_now(sub, config_for(sub, time_law=deploy.time_law)),
                         scenario.world.work_area)
        dep.start(h.t, {i: dropped_track(nominal[i][:2], nominal[i][2], ctls[index[i]].odom_continuous.pose, h.t)
                        for i in st.barrels})
        loc = Localizer(st.laser_pose, DetectorParams(radius=radius))
        began = h.t
        while dep.phase != DONE and h.t - began < STEP_TIMEOUT_S:
            if dep.phase in (FAILED, STOPPED):
                break
            lead_period(h, dep, ctls, ids, seq, st.laser_pose, lp, loc, circles_w, segments, radius, rng,
                        commanded=st.barrels)
            advance(h.control_period)
        if dep.phase != DONE:
            phase = dep.phase
            reason = f"station {st.station}: {dep.reason or f'not done within {STEP_TIMEOUT_S:g} s'}"
            break
    track = np.array(truth)
    figs = field_figures(times, {i: track[:, index[i]] for i in ids}, {}, plan.targets, (math.inf, math.inf),
                         scenario.world.work_area, radius)
    return HighwayResult(phase, reason, h.t, len(plan.steps), figs["final_error_m"], figs["min_separation_m"],
                         figs["collisions"], figs["work_area_violations"])
