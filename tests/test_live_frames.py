"""The live view's frames for a lead that drives (issue 13): map -> lead/base_link -> laser, composed, put the laser
where the simulator casts the scan from (the lead's mount on its vehicle), so a viewer draws the scan there."""
from __future__ import annotations

import math

import pytest

from rsb_common import topics
from rsb_common.geometry import to_map_frame
from rsb_common.scenario import load_scenario
from rsb_lead.stationed_deployment import laser_from_vehicle
from rsbtools.live import lead_frames

from conftest import REPO


@pytest.mark.parametrize("pose", [(-20.0, -6.0, 0.0), (123.4, -6.0, 0.0), (50.0, -5.5, math.pi)])
def test_map_lead_laser_compose_to_the_lasers_map_pose(pose):
    lead = load_scenario(REPO / "scenarios" / "highway_45mph.yaml").lead
    frames = lead_frames(pose, lead.laser_mount)
    assert [f[:2] for f in frames] == [(topics.MAP_FRAME, topics.LEAD_FRAME), (topics.LEAD_FRAME, topics.LASER_FRAME)]
    composed = to_map_frame(frames[0][2], [frames[1][2]])[0]
    expected = laser_from_vehicle(pose, lead.laser_mount)
    assert composed[:2] == pytest.approx(expected[:2], abs=1e-9)
    assert math.remainder(composed[2] - expected[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
