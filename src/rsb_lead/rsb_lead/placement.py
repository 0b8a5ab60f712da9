"""Seeded random placements of the barrels on the shoulder (thesis 6.3: "five robots were randomly placed on the shoulder"), for the field test and the campaign.

ROS-free. A placement draws x along the road and y across the shoulder band of the scenario,
and a heading within +-max_yaw of the road's direction. It keeps only draws a person would
accept: barrels at least `separation` apart, clear of the lead, and each in the lead's view with
at least `min_beams` laser beams (thesis 3.4.4), since the lead must see a barrel to identify it.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from rsb_common.geometry import points_in_polygon, wrap_angle
from rsb_common.scenario import BarrelSpec

from .coordination_space import interval_visible_beams
from .planner import config_for


def random_shoulder(scenario, seed: int, x_range=(1.0, 10.0), y_range=(-4.6, -3.6), max_yaw: float = 0.2,
                    separation: float = 1.0, min_beams: int = 8, tries: int = 10000):
    """The scenario with its barrels (same ids) at seeded random poses on the shoulder."""
    rng = np.random.default_rng(seed)
    cfg = config_for(scenario)
    ids = scenario.barrel_ids()
    lead = np.asarray(scenario.laser.pose[:2])
    for _ in range(tries):
        xy = np.column_stack([rng.uniform(*x_range, len(ids)), rng.uniform(*y_range, len(ids))])
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1]) + np.eye(len(ids)) * 1e9
        if d.min() < separation or np.hypot(*(xy - lead).T).min() < cfg.lead_clearance + 0.3:
            continue
        if not points_in_polygon(xy, scenario.world.work_area).all():
            continue
        if min(int(interval_visible_beams(cfg, xy[k], [xy[m] for m in range(len(ids)) if m != k])) for k in range(len(ids))) \
                < min_beams:
            continue
        yaw = rng.uniform(-max_yaw, max_yaw, len(ids))
        barrels = tuple(BarrelSpec(i, (float(x), float(y), float(wrap_angle(float(t)))))
                        for i, (x, y), t in zip(ids, xy, yaw, strict=True))
        return replace(scenario, barrels=barrels, seed=seed)
    raise ValueError(f"no placement of {len(ids)} barrels found in {tries} draws (seed {seed})")
