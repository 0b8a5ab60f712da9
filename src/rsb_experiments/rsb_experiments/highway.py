"""A full-size closure deployed in one process from a lead that drives the shoulder (issue 13; the chapter-6.3 field test, station by station), without DDS.

The same objects as the field test (field_test.lead_period): the simulator's plant and LMS200,
every barrel's LocalController, the lead's Localizer, and the lead node's StationedDeployment
(rsb_lead.stationed_deployment), which drives, stands, localizes itself and deploys each station's
barrels with a Deployment. The lead's base is the simulator's LeadVehicle: it drives to each goal
x by its own pose estimate, so its true stop is off by its pose source's drift. The laser rides on
it (the scan is cast from the vehicle's true laser pose), and the lead turns the detections into
the map frame with the pose it estimated (`scan_pose`). Its pose source is the simulator's
PoseSource with the scenario's `lead.pose_noise`, at POSE_RATE_HZ.

With retrieve=True the closure is then collected the same way, the stations in reverse, each barrel back
to its drop spot, from the deployment's tracks.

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
from rsb_lead.drive_through import DriveThroughDeployment
from rsb_lead.field_metrics import field_figures
from rsb_lead.localization import DetectorParams, Localizer
from rsb_lead.station_plan import plan_step, plan_with_stations
from rsb_lead.stationed_deployment import StationConfig, StationedDeployment
from rsb_sim.dynamics import OdometryErrors, PlantParams
from rsb_sim.laser import LaserParams
from rsb_sim.lead_vehicle import LeadVehicle, LeadVehicleParams, PoseNoiseParams, PoseSource
from rsb_sim.loader import DROP_JITTER_M, DROP_YAW_JITTER

from .field_test import lead_period
from .harness import Harness

STEP_TIMEOUT_S = 120.0                   # s of sim time a station may take beyond its planned drive
SERIAL_CONE_MACHINE_S = 10.0             # s per device (issue 13's yardstick)
POSE_RATE_HZ = 10.0                      # the lead's pose source (sim_node's lead_pose_rate default)


@dataclass
class Retrieval:
    phase: str
    reason: str
    time_s: float                 # sim time from the retrieval's start to its last station's end
    stations: int
    final_errors: dict            # id -> m, true position to its drop spot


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
    retrieval: Retrieval | None = None   # with retrieve=True, after a completed deployment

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
                station: StationConfig | None = None, retrieve: bool = False, mode: str = "stop") -> HighwayResult:
    """Deploy the scenario's closure (it has a lead block) station by station in process; retrieve: then collect it,
    the stations in reverse, each barrel back to its drop spot (from the deployment's tracks). mode "drive": the
    lead drives through and stops only where it must (drive_through.DriveThroughDeployment)."""
    plan = plan_with_stations(scenario, mode=mode)
    if not plan.report["ok"]:
        raise ValueError(f"{scenario.source}: the stationed plan is invalid: {'; '.join(plan.report['problems'])}")
    ids, lead = scenario.barrel_ids(), scenario.lead
    rng = np.random.default_rng(seed)
    nominal = {b.id: tuple(b.pose) for b in scenario.barrels}
    landed = [(x + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M), y + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M),
               yaw + rng.uniform(-DROP_YAW_JITTER, DROP_YAW_JITTER)) for x, y, yaw in (nominal[i] for i in ids)]
    ctls = [LocalController(controller(barrel_id=i)) for i in ids]
    w = _World(scenario, Harness(landed, ctls, plant, errors), ctls, rng,
               LeadVehicle(LeadVehicleParams.from_spec(lead), lead.start_pose),
               PoseSource(PoseNoiseParams.from_spec(lead.pose_noise), seed=rng))
    planner_for = planner_now(scenario, time_law=deploy.time_law)
    if mode == "drive":
        sd = DriveThroughDeployment(scenario, plan, deploy, planner_for, scenario.world.work_area)
    else:
        sd = StationedDeployment(scenario, plan, deploy, planner_for, station, scenario.world.work_area)
    lead_errors = w.run(sd)
    figs = w.figures(plan.targets)
    result = HighwayResult(sd.phase, sd.reason, w.h.t, len(plan.steps), figs["final_error_m"],
                           figs["min_separation_m"], figs["collisions"], figs["work_area_violations"], lead_errors)
    if not retrieve or sd.phase != DONE:
        return result
    back = plan_with_stations(scenario, retrieve=True)
    if not back.report["ok"]:
        raise ValueError(f"{scenario.source}: the retrieval plan is invalid: {'; '.join(back.report['problems'])}")
    began = w.h.t
    rd = StationedDeployment(scenario, back, deploy, planner_for, station, scenario.world.work_area, tracks=sd.tracks)
    lead_errors += w.run(rd)
    figs = w.figures({i: tuple(nominal[i][:2]) for i in ids})
    result.retrieval = Retrieval(rd.phase, rd.reason, w.h.t - began, len(back.steps), figs["final_error_m"])
    result.min_separation_m = figs["min_separation_m"]
    result.collisions, result.work_area_violations = figs["collisions"], figs["work_area_violations"]
    result.lead_errors = lead_errors
    return result


class _World:
    """The plant, the barrels' controllers, the laser, the lead vehicle and its pose source, stepped together."""

    def __init__(self, scenario, h: Harness, ctls, rng, vehicle: LeadVehicle, source: PoseSource):
        self.scenario, self.h, self.ctls, self.rng = scenario, h, ctls, rng
        self.vehicle, self.source = vehicle, source
        self.ids, self.radius = scenario.barrel_ids(), scenario.robot.radius
        self.lp = LaserParams(resolution_deg=scenario.laser.resolution_deg, max_range=scenario.laser.max_range)
        self.circles_w, self.segments = world_geometry(scenario.world.features)
        self.seq = {i: 0 for i in self.ids}
        self.times, self.truth = [], []
        self.pose_every = max(1, round(1.0 / (POSE_RATE_HZ * h.control_period)))
        self.periods = 0

    def sd_pose(self, sd) -> None:
        sd.on_lead_pose(self.h.t, self.source.measure(self.vehicle.true_pose), self.source.covariance)
        sd.on_lead_twist(self.h.t, *self.source.measure_twist(self.vehicle.speed, 0.0), self.source.twist_variances)

    def run(self, sd, serve=None, cap_s: float | None = None) -> tuple:
        """Run a sequence with the Deployment's interface (a StationedDeployment, a ZoneSequence) to its end, the base
        steered on its own estimate; per localization of the lead (m, its own position error; landmarks used).
        serve(t): called every period before the lead's (the base's loader). cap_s: the sequence is stopped after this
        long; without it, each station of a StationedDeployment after its drive and STEP_TIMEOUT_S."""
        h, vehicle, source = self.h, self.vehicle, self.source
        loc = Localizer(sd.scan_pose, DetectorParams(radius=self.radius))
        lead_errors = []
        self.sd_pose(sd)
        sd.start(h.t)
        began = station_began = h.t
        k, sent_goal = sd.k, None
        while sd.phase not in (DONE, FAILED, STOPPED):
            if cap_s is not None:
                if h.t - began > cap_s:
                    sd.stop(h.t, f"not ended within {cap_s:.0f} s")
                    break
            else:
                if sd.k != k:
                    station_began, k = h.t, sd.k
                limit = STEP_TIMEOUT_S + (sd.step.drive_s if sd.step is not None else 0.0)
                if h.t - station_began > limit:
                    sd.stop(h.t, f"station {sd.k + 1} not done within {limit:.0f} s (its drive and {STEP_TIMEOUT_S:g} s)")
                    break
            goal = sd.drive_goal
            if goal is not None:
                # the base steers on its own estimate: it stops where the pose source reads the goal
                target = goal - source.drift[0]
                if vehicle.arrived:
                    if abs(target - vehicle.true_pose[0]) > 1e-3:
                        vehicle.drive_to(target)
                elif goal != sent_goal:          # a lead that drives through moves its goal on while it drives
                    vehicle.retarget(target)
                sent_goal = goal
            if serve is not None:
                serve(h.t)
            loc.laser_pose = sd.scan_pose_at(h.t)
            lead_period(h, sd, self.ctls, self.ids, self.seq, vehicle.laser_pose, self.lp, loc, self.circles_w,
                        self.segments, self.radius, self.rng)
            if len(sd.localized) > len(lead_errors):
                _, _, est, _, used = sd.localized[-1]
                tx, ty, _ = vehicle.true_pose
                lead_errors.append((math.hypot(est[0] - tx, est[1] - ty), used))
            if self.advance():
                self.sd_pose(sd)
        return tuple(lead_errors)

    def advance(self) -> bool:
        """One control period of the plant and the vehicle, recorded; whether the pose source has a new fix."""
        h = self.h
        h.run(h.control_period)
        self.vehicle.step(h.control_period)
        self.periods += 1
        self.times.append(h.t)
        self.truth.append(h.plant.pose[:, :2].copy())
        return self.periods % self.pose_every == 0

    def idle(self, until: float) -> None:
        """Run on with no deployment (the barrels hold) until sim time `until`."""
        while self.h.t < until - 1e-9:
            self.advance()

    def drive(self, x: float, timeout_s: float = 600.0) -> None:
        """Drive the lead's base to vehicle x (steering on its own estimate, as for a station) and wait until it stops."""
        self.vehicle.drive_to(x - self.source.drift[0])
        began = self.h.t
        self.advance()
        while not self.vehicle.arrived:
            if self.h.t - began > timeout_s:
                raise RuntimeError(f"the lead did not reach x = {x:.1f} m within {timeout_s:g} s")
            self.advance()

    def figures(self, goals: dict) -> dict:
        track = np.array(self.truth)
        index = {i: k for k, i in enumerate(self.ids)}
        return field_figures(self.times, {i: track[:, index[i]] for i in self.ids}, {}, goals, (math.inf, math.inf),
                             self.scenario.world.work_area, self.radius)
