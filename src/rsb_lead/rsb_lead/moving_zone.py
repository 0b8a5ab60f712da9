"""A work zone that moves with the crew (issue 13; thesis 1.1: barrels that follow the work crew): the closure advances one taper interval at a time, the taper stepping across and its rearmost device leapfrogged to the tangent's front.

ROS-free. The closure of a moving zone is one lattice along the road (formation.merging_taper with
uniform=True): column c lies at x = start_x + c * spacing, the taper's T devices ramp across the lane
from the edge line (slot 0) to the far line (slot T - 1), and the tangent continues on the far line at
the same spacing. Layout k is that closure advanced by k columns: its slot j stands in column k + j.

A shift from layout k - 1 to layout k moves the fewest devices:

- every taper device but the last steps across within its own column, to the slot below its own
  (|y_j+1 - y_j| = lane width / (T - 1), 0.30 m at 45 mph): the taper is whole before, during and after;
- the taper's end and the tangent stand: their column's slot keeps its place;
- the device at the taper's upstream end (the rearmost, column k - 1) is freed. It drives onto the
  shoulder, the lead loads it, carries it along the shoulder and sets it down beside the new front
  column k + n - 1, and it drives across to its slot there (leapfrogging).

The activity area (goal.moving_zone: speed, length) advances continuously in +x, the direction of
traffic, inside the closed lane along the tangent. Shift k is due when the area has advanced k - 1
columns, so the first one is due at once. Its start is placed so that the buffer upstream of it (to the
taper's end) and the tangent's cover downstream of it have equal margins just before a shift.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .formation import taper_for_scenario, taper_positions


@dataclass(frozen=True)
class ZoneLattice:
    start_x: float        # m, map x of column 0 (the closure's upstream end in layout 0)
    spacing: float        # m between columns
    ys: tuple             # map y of each slot (T on the taper, then the tangent on the far line)
    taper: int            # T, devices in the taper (its last one on the far line)

    @property
    def n(self) -> int:
        return len(self.ys)

    def slot(self, k: int, j: int) -> tuple:
        """Map (x, y) of slot j in layout k (column k + j)."""
        return (self.start_x + (k + j) * self.spacing, self.ys[j])

    def layout(self, k: int) -> list:
        return [self.slot(k, j) for j in range(self.n)]

    def taper_end_x(self, k: int) -> float:
        return self.slot(k, self.taper - 1)[0]

    def front_x(self, k: int) -> float:
        return self.slot(k, self.n - 1)[0]


@dataclass(frozen=True)
class Shift:
    k: int                # the layout it moves to (1, 2, ...)
    due_s: float          # zone time (s since the zone began) it is due
    across: dict          # id -> (x, y): the taper devices stepping across to the slot below theirs
    freed: int            # the rearmost device, leapfrogged
    pickup: tuple         # (x, y) where it waits on the shoulder for the lead to load it
    drop: tuple           # (x, y, yaw) where the lead sets it down, beside its new slot
    slot: tuple           # (x, y) its slot at the tangent's front
    holders: tuple        # device id per slot of layout k, slot 0 first


@dataclass(frozen=True)
class MovingZonePlan:
    lattice: ZoneLattice
    speed: float          # m/s of the activity area
    length: float         # m of the activity area
    area_start_x: float   # m, map x of the activity area's upstream end at zone time 0
    holders: tuple        # device id per slot of layout 0
    drop_y: float         # m, map y of the shoulder row the freed devices wait and are set down on
    drop_yaw: float       # rad, how a device is set down (facing across the road)

    @property
    def period_s(self) -> float:
        """s between shifts: the area advances one column."""
        return self.lattice.spacing / self.speed

    def due_s(self, k: int) -> float:
        return (k - 1) * self.period_s

    def area(self, t: float) -> tuple:
        """The activity area's (upstream x, downstream x) at zone time t."""
        a = self.area_start_x + self.speed * t
        return (a, a + self.length)

    def shift(self, k: int, holders: tuple) -> Shift:
        """Shift k (layout k - 1 held by `holders`, one id per slot) to layout k."""
        lat = self.lattice
        across = {holders[j + 1]: lat.slot(k, j) for j in range(lat.taper - 1)}
        freed = holders[0]
        x_old = lat.slot(k - 1, 0)[0]
        slot = lat.slot(k, lat.n - 1)
        return Shift(k, self.due_s(k), across, freed, (x_old, self.drop_y), (slot[0], self.drop_y, self.drop_yaw),
                     slot, tuple(holders[1:]) + (freed,))


def zone_lattice(scenario) -> ZoneLattice:
    """The lattice of the scenario's closure (it has goal.moving_zone): its targets are layout 0."""
    c = scenario.lane_closure
    if c is None or scenario.moving_zone is None:
        raise ValueError(f"{scenario.source}: a moving zone needs goal.lane_closure and goal.moving_zone")
    points = taper_for_scenario(scenario)
    t = min(taper_positions(c), len(points))
    xs = [p[0] for p in points]
    spacing = (xs[-1] - xs[0]) / (len(xs) - 1)
    if any(abs(b - a - spacing) > 1e-6 for a, b in zip(xs, xs[1:], strict=False)):
        raise ValueError(f"{scenario.source}: the closure is not one lattice along the road (a layout block?)")
    return ZoneLattice(xs[0], spacing, tuple(p[1] for p in points), t)


def plan_moving_zone(scenario, holders: dict) -> MovingZonePlan:
    """The moving zone of the scenario: holders id -> (x, y) target of layout 0 (the deployment's targets). The
    tangent must hold the activity area with a column to spare; else a clear error names the figures."""
    lat = zone_lattice(scenario)
    zone, lead = scenario.moving_zone, scenario.lead
    if lead is None:
        raise ValueError(f"{scenario.source}: a moving zone needs the scenario's lead block (it carries the devices)")
    tangent = lat.n - lat.taper
    # margins just before a shift: buffer b0 - spacing (after the shift the taper's end is a column nearer) and
    # cover tangent * spacing - b0 - length; equal when b0 = (tangent * spacing - length + spacing) / 2
    b0 = (tangent * lat.spacing - zone.length + lat.spacing) / 2.0
    margin = b0 - lat.spacing
    if margin <= 0:
        need = math.floor((zone.length + lat.spacing) / lat.spacing) + 1
        raise ValueError(f"{scenario.source}: goal.moving_zone: an activity area of {zone.length:g} m needs a tangent "
                         f"of at least {need} devices at {lat.spacing:.2f} m (it has {tangent}); fix: more barrels "
                         f"or a shorter zone")
    slots = lat.layout(0)
    order = []
    for x, y in slots:
        who = [i for i, p in holders.items() if math.hypot(p[0] - x, p[1] - y) < 1e-6]
        if len(who) != 1:
            raise ValueError(f"moving zone: slot ({x:.2f}, {y:.2f}) of the closure has {len(who)} targets given")
        order.append(who[0])
    drop_y = min(b.pose[1] for b in scenario.barrels) if lead.shoulder_y < lat.ys[0] else \
        max(b.pose[1] for b in scenario.barrels)
    drop_yaw = float(scenario.barrels[0].pose[2])
    return MovingZonePlan(lat, zone.speed, zone.length, lat.taper_end_x(0) + b0, tuple(order), drop_y, drop_yaw)


def taper_out_time(times, positions: dict, slots: dict, tolerance: float) -> tuple:
    """(longest s, id): the longest stretch in which a taper device stood more than `tolerance` from every slot the
    closure gave it then. times (T,); positions id -> (T, 2) true (NaN while it rides on the lead); slots id ->
    (T, S, 2) its taper slots at each time (its old and its new while it steps across; NaN: not on the taper)."""
    t = np.asarray(times, float)
    best, who = 0.0, None
    for i, p in positions.items():
        s = np.asarray(slots[i], float)
        d = np.linalg.norm(s - np.asarray(p, float)[:, None, :], axis=-1)          # (T, S), NaN where none
        on = ~np.isnan(d).all(axis=1)
        out = on & (np.where(np.isnan(d), np.inf, d).min(axis=1) > tolerance)
        if not out.any():
            continue
        edges = np.diff(np.concatenate([[0], out.astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        t_end = np.append(t, t[-1])[ends]                  # the first sample back in place (or the end)
        longest = t_end - t[starts]
        k = int(np.argmax(longest))
        if longest[k] > best:
            best, who = float(longest[k]), i
    return best, who
