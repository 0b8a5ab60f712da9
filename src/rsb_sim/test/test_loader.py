"""The lead base's loader (rsb_sim.loader): one job at a time, only while the vehicle stands, within its reach; a
barrel taken aboard leaves the road, one set down lands within the drop jitter; a refused job changes nothing."""
import math

import numpy as np
import pytest

from rsb_sim.loader import ABOARD_Y, LOAD, UNLOAD, Loader, LoaderParams
from rsb_sim.world_events import WorldMonitor

VEHICLE = (10.0, -6.0, 0.0)


class Plant:
    def __init__(self, poses):
        self.pose = np.array(poses, float)

    def displace(self, k, pose):
        self.pose[k] = pose


def test_a_barrel_goes_aboard_after_the_jobs_duration_and_is_set_down_where_the_lead_says():
    plant, loader = Plant([(10.0, -3.6, 1.57), (30.0, 0.0, 0.0)]), Loader(LoaderParams(duration_s=5.0), np.random.default_rng(1))
    assert loader.request(100.0, LOAD, 0, None, VEHICLE, True, plant.pose[0, :2]) == ""
    assert loader.poll(104.9, plant.displace) is None and loader.remaining(104.0) == pytest.approx(1.0)
    assert plant.pose[0, 1] == -3.6                       # still on the road until the job ends
    job = loader.poll(105.0, plant.displace)
    assert job.op == LOAD and loader.aboard == {0} and plant.pose[0, 1] == ABOARD_Y
    drop = (11.0, -3.6, math.pi / 2)
    assert loader.request(200.0, UNLOAD, 0, drop, VEHICLE, True, plant.pose[0, :2]) == ""
    assert loader.poll(205.0, plant.displace).op == UNLOAD and loader.aboard == set()
    p = loader.params
    assert abs(plant.pose[0, 0] - 11.0) <= p.drop_jitter_m and abs(plant.pose[0, 1] + 3.6) <= p.drop_jitter_m
    assert abs(plant.pose[0, 2] - math.pi / 2) <= p.drop_yaw_jitter
    assert tuple(plant.pose[1]) == (30.0, 0.0, 0.0)      # the other barrel untouched


@pytest.mark.parametrize("op,k,drop,standing,text", [
    (LOAD, 1, None, True, "stands 20.88 m from the vehicle (the loader reaches 3 m)"),
    (LOAD, 0, None, False, "the vehicle is moving"),
    (UNLOAD, 0, (11.0, -3.6, 0.0), True, "it is not aboard"),
    ("throw", 0, None, True, "unknown loader operation 'throw'"),
])
def test_a_job_the_loader_cannot_do_is_refused_with_its_reason_and_nothing_moves(op, k, drop, standing, text):
    plant, loader = Plant([(10.0, -3.6, 0.0), (30.0, 0.0, 0.0)]), Loader(LoaderParams(), np.random.default_rng(1))
    before = plant.pose.copy()
    assert text in loader.request(0.0, op, k, drop, VEHICLE, standing, plant.pose[k, :2])
    assert loader.job is None and loader.poll(100.0, plant.displace) is None
    assert (plant.pose == before).all() and loader.aboard == set()


def test_the_loader_takes_one_job_at_a_time_and_sets_down_only_within_its_reach():
    plant, loader = Plant([(10.0, -3.6, 0.0), (11.0, -3.6, 0.0)]), Loader(LoaderParams(), np.random.default_rng(1))
    assert loader.request(0.0, LOAD, 0, None, VEHICLE, True, plant.pose[0, :2]) == ""
    assert "busy" in loader.request(1.0, LOAD, 1, None, VEHICLE, True, plant.pose[1, :2])
    loader.poll(5.0, plant.displace)
    assert "the drop pose is 20.10 m from the vehicle" in loader.request(6.0, UNLOAD, 0, (30.0, -4.0, 0.0), VEHICLE,
                                                                           True, plant.pose[0, :2])
    assert "not finite" in loader.request(6.0, UNLOAD, 0, (math.nan, -4.0, 0.0), VEHICLE, True, plant.pose[0, :2])
    assert loader.aboard == {0} and plant.pose[0, 1] == ABOARD_Y


@pytest.mark.parametrize("field,value", [("duration_s", -1.0), ("reach_m", math.inf), ("drop_jitter_m", math.nan)])
def test_loader_parameters_are_checked(field, value):
    with pytest.raises(ValueError, match=f"loader {field} must be finite and >= 0"):
        LoaderParams(**{field: value})


def test_a_barrel_off_the_road_neither_touches_nor_leaves_the_work_area():
    m = WorldMonitor([1, 2], [(0, 0), (10, 0), (10, 10), (0, 10)], radius=0.25)
    assert m.update([(1, 1, 0), (1.3, 1, 0)], on_road=[True, False]) == []
    assert m.update([(1, 1, 0), (5, ABOARD_Y, 0)], on_road=[True, False]) == []
    ev = m.update([(1, 1, 0), (1.3, 1, 0)])                 # set down touching barrel 1
    assert [ids for _, ids, _ in ev] == [[1, 2]] and m.contacts == 1
