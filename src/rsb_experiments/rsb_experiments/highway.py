"""A full-size closure deployed in one process from a lead that drives the shoulder (issue 13; the chapter-6.3 field test, station by station), without DDS.

The same objects as the field test (field_test.lead_period): the simulator's plant and LMS200,
every barrel's LocalController, the lead's Localizer, and the lead node's StationedDeployment
(rsb_lead.stationed_deployment), which drives, stands, localizes itself and deploys each station's
barrels with a Deployment. The lead's base is the simulator's LeadVehicle: it drives to each goal
x by its own pose estimate, so its true stop is off by its pose source's drift. The laser rides on
it (the scan is cast from the vehicle's true laser pose), and the lead turns the detections into
the map frame with the pose it estimated (`scan_pose`). Its pose source is the simulator's
PoseSource with the scenario's `lead.pose_noise`, at POSE_RATE_HZ.

The seed draws the laser's noise, the pose source's errors and how each barrel lands when dropped:
up to DROP_JITTER_M from its spot and DROP_YAW_JITTER off its heading. The lead plans from the
nominal drop.
"""
from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import dataclass

import numpy as np

from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_common.raycast import world_geometry
from rsb_lead.deployment import DONE, FAILED, STOPPED, DeployConfig
from rsb_lead.field_metrics import field_figures
from rsb_lead.localization import DetectorParams, Localizer
from rsb_lead.station_plan import plan_step, plan_with_stations
from rsb_lead.stationed_deployment import StationConfig, StationedDeployment
from rsb_sim.dynamics import OdometryErrors, PlantParams
from rsb_sim.laser import LaserParams
from rsb_sim.lead_vehicle import LeadVehicle, LeadVehicleParams, PoseNoiseParams, PoseSource

from .field_test import lead_period
from .harness import Harness

DROP_JITTER_M = 0.05                     # m, each axis, uniform: where a dropped barrel lands
DROP_YAW_JITTER = math.radians(3.0)      # rad, uniform: how it is turned
STEP_TIMEOUT_S = 120.0                   # s of sim time a station (drive and deployment) may take
SERIAL_CONE_MACHINE_S = 10.0             # s per device (issue 13's yardstick)
POSE_RATE_HZ = 10.0                      # the lead's pose source (sim_node's lead_pose_rate default)


@dataclass
class HighwayResult:
    phase: str                    # "done", or the phase it ended in
    reason: str
    time_s: float                 # sim time from the lead's start to the last station's end
    stations: int
    final_errors: dict            # id -> m, true position to target
    min_separation_m: float       # true centres, whole run
    collisions: int               # contacts (true centres < 2 radii), counted as the field test counts them
    work_area_violations: int     # a barrel centre leaving the work area, likewise
    lead_errors: tuple = ()       # per station: (m, position error of the lead's own localized pose; landmarks used)

    @property
    def per_device_s(self) -> float:
        return self.time_s / max(1, len(self.final_errors))

    @property
    def max_lead_error_m(self) -> float:
        return max((e for e, _ in self.lead_errors), default=math.nan)


def planner_now(scenario, **config):
    """StationedDeployment's planner_for, planning at once (in process there is no heartbeat to keep going)."""
    def planner_for(laser_pose, targets, standing):
        def planner(starts):
            fut = Future()
            try:
                fut.set_result(plan_step(scenario, laser_pose, starts, targets, standing, **config))
            except ValueError as exc:
                fut.set_exception(exc)
            return fut
        return planner
    return planner_for


def run_highway(scenario, seed: int = 0, plant: PlantParams = PlantParams(), errors: OdometryErrors = OdometryErrors(),
                deploy: DeployConfig = DeployConfig(), controller=ControllerConfig,
                station: StationConfig | None = None) -> HighwayResult:
    """Deploy the scenario's closure (it has a lead block) station by station in process."""
    plan = plan_with_stations(scenario)
    if not plan.report["ok"]:
        raise ValueError(f"{scenario.source}: the stationed plan is invalid: {'; '.join(plan.report['problems'])}")
    ids, radius, lead = scenario.barrel_ids(), scenario.robot.radius, scenario.lead
    rng = np.random.default_rng(seed)
    nominal = {b.id: tuple(b.pose) for b in scenario.barrels}
    landed = [(x + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M), y + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M),
               yaw + rng.uniform(-DROP_YAW_JITTER, DROP_YAW_JITTER)) for x, y, yaw in (nominal[i] for i in ids)]
    ctls = [LocalController(controller(barrel_id=i)) for i in ids]
    h = Harness(landed, ctls, plant, errors)
    lp = LaserParams(resolution_deg=scenario.laser.resolution_deg, max_range=scenario.laser.max_range)
    circles_w, segments = world_geometry(scenario.world.features)
    vehicle = LeadVehicle(LeadVehicleParams.from_spec(lead), lead.start_pose)
    source = PoseSource(PoseNoiseParams.from_spec(lead.pose_noise), seed=rng)
    sd = StationedDeployment(scenario, plan, deploy, planner_now(scenario, time_law=deploy.time_law),
                             station, scenario.world.work_area)
    loc = Localizer(sd.scan_pose, DetectorParams(radius=radius))
    seq = {i: 0 for i in ids}
    index = {i: k for k, i in enumerate(ids)}
    times, truth, lead_errors = [], [], []
    pose_every = max(1, round(1.0 / (POSE_RATE_HZ * h.control_period)))
    sd.on_lead_pose(0.0, source.measure(vehicle.true_pose), source.covariance)
    sd.start(h.t)
    station_began, k = h.t, sd.k
    periods = 0
    while sd.phase not in (DONE, FAILED, STOPPED):
        if sd.k != k:
            station_began, k = h.t, sd.k
        if h.t - station_began > STEP_TIMEOUT_S:
            sd.stop(h.t, f"station {sd.k + 1} not done within {STEP_TIMEOUT_S:g} s")
            break
        goal = sd.drive_goal
        if goal is not None and vehicle.arrived and vehicle.goal is None:
            # the base steers on its own estimate: it stops where the pose source reads the goal
            target = goal - source.drift[0]
            if abs(target - vehicle.true_pose[0]) > 1e-3:
                vehicle.drive_to(target)
        loc.laser_pose = sd.scan_pose
        lead_period(h, sd, ctls, ids, seq, vehicle.laser_pose, lp, loc, circles_w, segments, radius, rng)
        if len(sd.localized) > len(lead_errors):
            _, _, est, _, used = sd.localized[-1]
            tx, ty, _ = vehicle.true_pose
            lead_errors.append((math.hypot(est[0] - tx, est[1] - ty), used))
        h.run(h.control_period)
        vehicle.step(h.control_period)
        periods += 1
        if periods % pose_every == 0:
            sd.on_lead_pose(h.t, source.measure(vehicle.true_pose), source.covariance)
        times.append(h.t)
        truth.append(h.plant.pose[:, :2].copy())
    track = np.array(truth)
    figs = field_figures(times, {i: track[:, index[i]] for i in ids}, {}, plan.targets, (math.inf, math.inf),
                         scenario.world.work_area, radius)
    return HighwayResult(sd.phase, sd.reason, h.t, len(plan.steps), figs["final_error_m"], figs["min_separation_m"],
                         figs["collisions"], figs["work_area_violations"], tuple(lead_errors))
