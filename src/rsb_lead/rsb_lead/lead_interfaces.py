"""The lead's typed interfaces (rsb_msgs LeadState, Plan, Deploy): phase names, and conversions of the deployment and the plan to and from messages.

The phase codes are LeadState.PHASE_*; PHASE_NAMES maps them to the names the deployment, the logs and
`rsb run` use. The readers (state_summary, plan_summary) take rclpy messages or rosbags' decoded
ones alike (they read fields only).
"""
from __future__ import annotations

import math

import numpy as np

from rsb_msgs.msg import BarrelProgress, LeadState, PlanarPose
from rsb_msgs.msg import Plan as PlanMsg

PHASE_NAMES = {getattr(LeadState, n): n.removeprefix("PHASE_").lower() for n in dir(LeadState)
               if n.startswith("PHASE_")}                     # code -> name, e.g. 5 -> 'done'
PHASE_CODES = {name: code for code, name in PHASE_NAMES.items()}
ENDED = ("done", "failed", "stopped")                         # a deployment in one of these is over


def phase_name(code: int) -> str:
    return PHASE_NAMES.get(int(code), f"unknown phase {code}")


def to_time(t: float, msg=None):
    """builtin_interfaces/Time of t seconds (filled into msg if given)."""
    from builtin_interfaces.msg import Time
    msg = msg if msg is not None else Time()
    ns = int(round(t * 1e9))
    msg.sec, msg.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return msg


def from_time(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def barrel_progress(dep, now: float, statuses: dict) -> list:
    """BarrelProgress of every barrel of a Deployment at time now (statuses: id -> latest BarrelStatus)."""
    out = []
    progress = dep.progress(now)
    for i in dep.ids:
        tr, st = dep.tracks[i], statuses.get(i)
        frac, dev = progress[i]
        b = BarrelProgress(barrel_id=i, progress=float(frac), deviation=float(dev),
                           final_error=float(dep.final_errors.get(i, math.nan)))
        if tr.fix is not None:
            yaw = tr.heading.heading if tr.heading.heading is not None else 0.0
            b.fix = PlanarPose(x=float(tr.fix[0]), y=float(tr.fix[1]), yaw=float(yaw))
            b.fix_age = float(now - tr.fix_time)
        else:
            b.fix = PlanarPose(x=math.nan, y=math.nan, yaw=math.nan)
            b.fix_age = math.inf
        verdict = dep.guard.get(i)
        b.guard = verdict.state if verdict is not None else BarrelProgress.GUARD_NONE
        b.displacement = float(verdict.distance) if verdict is not None else math.nan
        if st is not None:
            b.barrel_state, b.fault_flags = st.state, st.fault_flags
            b.last_reject_reason, b.last_reject_detail = st.last_reject_reason, st.last_reject_detail
        out.append(b)
    return out


def state_message(dep, now: float, run_enable: bool, statuses: dict, frame_id: str = "map") -> LeadState:
    """LeadState of a Deployment (rsb_lead.deployment) at time now on the lead clock."""
    msg = LeadState(phase=PHASE_CODES[dep.phase], reason=dep.reason, run_enable=bool(run_enable),
                    has_plan=dep.t0 is not None, max_deviation=float(dep.max_deviation))
    msg.limiting_barrel, msg.limiting_reason = dep.limiting(now)
    to_time(now, msg.header.stamp)
    msg.header.frame_id = frame_id
    if dep.t0 is not None:
        to_time(dep.t0, msg.plan_start)
    msg.barrels = barrel_progress(dep, now, statuses)
    return msg


def state_summary(msg) -> dict:
    """A LeadState as a plain dict: phase (name), reason, time (s), run_enable, max_deviation_m, plan_t0 (s or
    None), final_errors_m {id: m} of the placed barrels."""
    return {"phase": phase_name(msg.phase), "reason": msg.reason, "time": from_time(msg.header.stamp),
            "run_enable": bool(msg.run_enable), "max_deviation_m": float(msg.max_deviation),
            "plan_t0": from_time(msg.plan_start) if msg.has_plan else None,
            "final_errors_m": {int(b.barrel_id): float(b.final_error) for b in msg.barrels
                               if not math.isnan(b.final_error)}}


def plan_message(result, t0: float, dt: float = 0.1, frame_id: str = "map") -> PlanMsg:
    """rsb_msgs/Plan of a planner.PlanResult starting at t0 (lead clock): per barrel a nav_msgs/Path sampled every
    dt with stamps t0 + planned time."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    plan, v = result.plan, result.validation
    samples = plan.sample(dt)
    # per obstacle region (i, j, winner, spans...): the winner passes first
    order = [(int(w), int(j if w == i else i)) for i, j, w, *_ in plan.priorities]
    msg = PlanMsg(period=float(plan.config.period), time_law=int(plan.config.time_law),
                  makespan=float(plan.makespan), lower_bound=float(plan.lower_bound()),
                  plan_time=float(result.plan_time_s), combinations_tried=int(plan.combinations_tried),
                  priority_first=[a for a, _ in order], priority_second=[b for _, b in order],
                  min_separation=float(v["min_separation_m"]), in_work_area=bool(v["in_work_area"]),
                  visibility_ok=bool(v["visibility_ok"]), speed_ok=bool(v["speed_ok"]))
    to_time(t0, msg.header.stamp)
    msg.header.frame_id = frame_id
    ids = sorted(samples)
    msg.barrel_ids = ids
    for i in ids:
        path = Path()
        path.header = msg.header
        for t, x, y, yaw in samples[i]:
            ps = PoseStamped()
            ps.header.frame_id = frame_id
            to_time(t0 + t, ps.header.stamp)
            ps.pose.position.x, ps.pose.position.y = float(x), float(y)
            ps.pose.orientation.z, ps.pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
            path.poses.append(ps)
        msg.paths.append(path)
        tx, ty = result.targets.get(i, samples[i][-1, 1:3])
        msg.targets.append(PlanarPose(x=float(tx), y=float(ty), yaw=float(samples[i][-1, 3])))
    return msg


def plan_bytes(result, t0: float, frame_id: str = "map") -> bytes:
    """plan_message serialized (CDR), for a publisher's raw publish: built in the lead's worker process."""
    from rclpy.serialization import serialize_message
    return bytes(serialize_message(plan_message(result, t0, frame_id=frame_id)))


def plan_summary(msg) -> dict:
    """A Plan message as plain data: t0 (s), ids, trajectory {id: array (k, 4) of (t from t0, x, y, yaw)}, targets
    {id: (x, y)}, makespan_s, lower_bound_s, period_s, the validation and the priorities."""
    t0 = from_time(msg.header.stamp)
    traj = {}
    for i, path in zip(msg.barrel_ids, msg.paths, strict=True):
        rows = [(from_time(p.header.stamp) - t0, p.pose.position.x, p.pose.position.y,
                 2.0 * math.atan2(p.pose.orientation.z, p.pose.orientation.w)) for p in path.poses]
        traj[int(i)] = np.array(rows, dtype=float).reshape(-1, 4)
    return {"t0": t0, "ids": [int(i) for i in msg.barrel_ids], "trajectory": traj,
            "targets": {int(i): (t.x, t.y) for i, t in zip(msg.barrel_ids, msg.targets, strict=True)},
            "makespan_s": float(msg.makespan), "lower_bound_s": float(msg.lower_bound), "period_s": float(msg.period),
            "time_law": int(msg.time_law), "plan_time_s": float(msg.plan_time),
            "combinations_tried": int(msg.combinations_tried),
            "priorities": [(int(a), int(b)) for a, b in zip(msg.priority_first, msg.priority_second, strict=True)],
            "min_separation_m": float(msg.min_separation), "in_work_area": bool(msg.in_work_area),
            "visibility_ok": bool(msg.visibility_ok), "speed_ok": bool(msg.speed_ok)}


def _line_marker(ns: str, mid: int, kind: int, points, width: float, rgba, frame_id: str):
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker
    m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
    m.header.frame_id = frame_id
    m.pose.orientation.w = 1.0
    m.scale.x = width
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    m.points = [Point(x=float(x), y=float(y)) for x, y in points]
    return m


SCENE_COLORS = {"work_area": (0.1, 0.8, 0.1, 1.0), "edge": (0.95, 0.95, 0.95, 1.0), "lane": (0.7, 0.7, 0.7, 1.0),
                "curb": (0.35, 0.35, 0.35, 1.0), "laser": (0.1, 0.4, 1.0, 1.0), "laser_fov": (0.1, 0.4, 1.0, 0.5)}


def scene_markers(scenario, frame_id: str = "map"):
    """The lead's static scene as a MarkerArray: the work area, the road's edge and lane lines and the curb
    (rsb_common.road), the laser and its field of view at its range."""
    from visualization_msgs.msg import Marker, MarkerArray

    from rsb_common.road import laser_fan, road_lines

    area = list(scenario.world.work_area)
    arr = MarkerArray()
    arr.markers.append(_line_marker("work_area", 0, Marker.LINE_STRIP, area + area[:1], 0.06,
                                    SCENE_COLORS["work_area"], frame_id))
    for k, line in enumerate(road_lines(scenario)):
        arr.markers.append(_line_marker(f"road_{line.kind}", k, Marker.LINE_STRIP, line.points,
                                        0.2 if line.kind == "curb" else 0.12, SCENE_COLORS[line.kind], frame_id))
    x, y, yaw = scenario.laser.pose
    arr.markers.append(_line_marker("laser_fov", 0, Marker.LINE_STRIP, laser_fan((x, y, yaw), scenario.laser.max_range),
                                    0.04, SCENE_COLORS["laser_fov"], frame_id))
    laser = Marker(ns="laser", id=0, type=Marker.CUBE, action=Marker.ADD)
    laser.header.frame_id = frame_id
    laser.pose.position.x, laser.pose.position.y, laser.pose.position.z = float(x), float(y), 0.105
    laser.pose.orientation.z, laser.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    laser.scale.x, laser.scale.y, laser.scale.z = 0.156, 0.155, 0.21   # m, the LMS200's housing
    laser.color.r, laser.color.g, laser.color.b, laser.color.a = SCENE_COLORS["laser"]
    arr.markers.append(laser)
    return arr
