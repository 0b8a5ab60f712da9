"""A moving work zone run in one process (issue 13; thesis 1.1: barrels that follow the work crew): the closure advanced shift by shift, without DDS.

It starts from the deployed closure (the deployment itself is run_highway's): every device on its
layout-0 slot, landed within DROP_JITTER_M, and the lead's tracks of them from that deployment. The
lead's ZoneSequence (rsb_lead.zone_sequence) then runs each shift when it is due, as the lead node
would. The base's loader is the simulator's (rsb_sim.loader, as sim_node serves it): a job takes its
duration while the vehicle stands, a device aboard is kept by the plant out of the laser's reach (it
rides on the lead), and one set down lands within the drop jitter of where the lead sets it.

The same objects as run_highway (highway._World): the plant, the LMS200, every barrel's
LocalController, the lead's LeadVehicle on its RTK pose source, and the lead's StationedDeployment
for each step. The figures (ZoneResult) come from the plant's true positions.
"""
from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np

from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_lead.deployment import DONE, DeployConfig, dropped_track
from rsb_lead.field_metrics import field_figures
from rsb_lead.moving_zone import plan_moving_zone, taper_out_time
from rsb_lead.station_plan import closure_targets, plan_moves
from rsb_lead.stationed_deployment import StationConfig
from rsb_lead.zone_sequence import ZoneSequence
from rsb_sim.dynamics import OdometryErrors, PlantParams
from rsb_sim.lead_vehicle import LeadVehicle, LeadVehicleParams, PoseNoiseParams, PoseSource
from rsb_sim.loader import ABOARD_Y, DROP_JITTER_M, DROP_YAW_JITTER, Loader, LoaderParams

from .harness import Harness
from .highway import _World, planner_now

TOLERANCE_M = 0.10              # m: a taper device farther than this from its slot is out of place


@dataclass
class ZoneResult:
    phase: str                    # "done" when every shift completed
    reason: str
    shifts: list = field(default_factory=list)       # ShiftRecord
    zone_s: float = 0.0           # zone time measured
    moved: int = 0                # device moves: each step across, each leapfrog
    taper_out_s: float = 0.0      # the longest time a taper device stood more than TOLERANCE_M from its slots
    taper_out_id: int | None = None
    min_buffer_m: float = math.inf
    min_cover_m: float = math.inf
    min_separation_m: float = math.inf
    contacts: int = 0             # touch events (rsb_lead.field_metrics)
    work_area_violations: int = 0
    final_errors: dict = field(default_factory=dict)   # id -> m, true position to its slot in the last layout
    period_s: float = math.nan    # s between shifts (the zone advances one column)
    spacing_m: float = math.nan

    @property
    def per_minute(self) -> float:
        return self.moved / (self.zone_s / 60.0) if self.zone_s > 0 else math.nan

    @property
    def sustainable_m_per_min(self) -> float:
        """The zone speed the lead keeps up with: one column per its longest shift."""
        cycles = [s.cycle_s for s in self.shifts if s.phase == DONE]
        return self.spacing_m / max(cycles) * 60.0 if cycles else math.nan


def run_moving_zone(scenario, seed: int = 0, shifts: int = 2, plant: PlantParams = PlantParams(),
                    errors: OdometryErrors = OdometryErrors(), deploy: DeployConfig = DeployConfig(),
                    controller=ControllerConfig, station: StationConfig | None = None,
                    tolerance: float = TOLERANCE_M, loader: LoaderParams | None = None) -> ZoneResult:
    """Advance the scenario's closure (goal.moving_zone and a lead block) by `shifts` shifts, in process: the lead's
    ZoneSequence with the base's loader simulated (rsb_sim.loader); then the rest of the last shift's period."""
    ids, lead = scenario.barrel_ids(), scenario.lead
    drops = {b.id: tuple(b.pose) for b in scenario.barrels}
    targets = closure_targets(scenario, drops)
    zone = plan_moving_zone(scenario, targets)
    rng = np.random.default_rng(seed)
    yaw0 = zone.drop_yaw
    landed = [(targets[i][0] + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M),
               targets[i][1] + rng.uniform(-DROP_JITTER_M, DROP_JITTER_M),
               yaw0 + rng.uniform(-DROP_YAW_JITTER, DROP_YAW_JITTER)) for i in ids]
    ctls = [LocalController(controller(barrel_id=i)) for i in ids]
    w = _World(scenario, Harness(landed, ctls, plant, errors), ctls, rng,
               LeadVehicle(LeadVehicleParams.from_spec(lead), lead.start_pose),
               PoseSource(PoseNoiseParams.from_spec(lead.pose_noise), seed=rng))
    index = {i: k for k, i in enumerate(ids)}
    # the lead knows the closure from its deployment: every device where it placed it
    tracks = {i: dropped_track(targets[i], yaw0) for i in ids}
    seq = ZoneSequence(scenario, zone, deploy, planner_now(scenario, time_law=deploy.time_law), _plan_now(scenario),
                       tracks, shifts, station, scenario.world.work_area)
    h, vehicle = w.h, w.vehicle
    t0 = h.t
    base = Loader(loader or LoaderParams(), rng)

    def serve(t: float) -> None:
        """The base's loader: the sequence's request taken (or refused at once with the reason), and its end."""
        if seq.loader is not None and base.job is None:
            op, i, drop = seq.loader
            problem = base.request(t, op, index[i], drop, vehicle.true_pose, vehicle.arrived, h.plant.pose[index[i], :2])
            if problem:
                seq.on_loader(t, False, problem)
        if base.poll(t, h.plant.displace) is not None:
            seq.on_loader(t, True)
    w.run(seq, serve, cap_s=zone.due_s(shifts + 1) + 600.0)
    result = ZoneResult(seq.phase, seq.reason, list(seq.records), period_s=zone.period_s,
                        spacing_m=zone.lattice.spacing)
    result.moved = sum((1 if not math.isnan(r.loaded_s) else 0) + (len(zone.lattice.ys[:zone.lattice.taper]) - 1
                                                                     if not math.isnan(r.across_done_s) else 0)
                       for r in seq.records)
    if seq.phase == DONE:
        w.idle(t0 + zone.due_s(shifts + 1))      # the last shift's whole period: the cover shrinks until the next
    _figures(result, w, zone, ids, index, seq, t0, tolerance)
    return result


def _plan_now(scenario):
    """ZoneSequence's plan_for, planning at once."""
    def plan_for(current, goals, lead_x, dropped):
        fut = Future()
        try:
            fut.set_result(plan_moves(scenario, current, goals, lead_x, dropped=dropped))
        except ValueError as exc:
            fut.set_exception(exc)
        return fut
    return plan_for


def _figures(result: ZoneResult, w: _World, zone, ids, index, seq, t0: float,
             tolerance: float) -> None:
    lat = zone.lattice
    times = np.asarray(w.times)
    xy = np.asarray(w.truth)                                   # (T, N, 2)
    on_road = xy[:, :, 1] < ABOARD_Y / 2                      # (T, N): a device aboard rides at ABOARD_Y
    result.zone_s = float(times[-1] - t0) if len(times) else 0.0
    positions = {i: np.where(on_road[:, index[i], None], xy[:, index[i]], np.nan) for i in ids}
    # separation, contacts and work-area exits of the devices on the road (NaN: aboard), as the field test counts them
    figs = field_figures(times, positions, {}, {}, (math.inf, math.inf), w.scenario.world.work_area, w.radius)
    result.min_separation_m, result.contacts = figs["min_separation_m"], figs["collisions"]
    result.work_area_violations = figs["work_area_violations"]
    # the taper: each device's slots over time (its old and its new while it steps across)
    slots = {i: np.full((len(times), 2, 2), np.nan) for i in ids}
    current: dict = {}
    events = seq.taper_slots
    bounds = [e[0] for e in events] + [math.inf]
    for (ta, who), tb in zip(events, bounds[1:], strict=True):
        current.update(who)
        sel = (times >= ta) & (times < tb)
        for i, sl in current.items():
            slots[i][sel] = np.asarray([sl[0], sl[-1]]) if sl else np.nan
    result.taper_out_s, result.taper_out_id = taper_out_time(times, positions, slots, tolerance)
    # buffer (the taper's end to the activity area) and cover (the activity area to the front device in place)
    zt = times - t0
    area_lo = zone.area_start_x + zone.speed * zt
    # the taper's end is a column further from a shift's start, the front once its device stands at its slot
    k_end = _stepwise(times, [(t0, 0)] + [(t0 + r.began_s, r.k) for r in result.shifts])
    k_front = _stepwise(times, [(t0, 0)] + [(t0 + r.done_s, r.k) for r in result.shifts if r.phase == DONE])
    result.min_buffer_m = float(np.min(area_lo - (lat.start_x + (k_end + lat.taper - 1) * lat.spacing)))
    result.min_cover_m = float(np.min(lat.start_x + (k_front + lat.n - 1) * lat.spacing - (area_lo + zone.length)))
    final = {}
    k_last = max([r.k for r in result.shifts if r.phase == DONE], default=0)
    for j, i in enumerate(seq.holders):
        x, y = lat.slot(k_last, j)
        final[i] = float(math.hypot(xy[-1, index[i], 0] - x, xy[-1, index[i], 1] - y))
    result.final_errors = final


def _stepwise(times: np.ndarray, steps: list) -> np.ndarray:
    """The value of a step function [(from time, value), ...] at each time."""
    at = np.array([s[0] for s in steps])
    val = np.array([s[1] for s in steps])
    return val[np.searchsorted(at, times, side="right") - 1]
