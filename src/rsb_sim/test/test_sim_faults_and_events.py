"""Simulator features without a graph: world events, the radio model, fault injection."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_common.geometry import points_in_polygon
from rsb_msgs.msg import SimEvent
from rsb_msgs.srv import InjectFault
from rsb_sim import faults, world_events
from rsb_sim.dynamics import BarrelPlant
from rsb_sim.faults import FaultError, FaultInjector
from rsb_sim.radio import RadioLink
from rsb_sim.world_events import WorldMonitor

SQUARE = [(0, 0), (10, 0), (10, 10), (0, 10)]


def test_points_in_polygon_convex_and_concave():
    assert points_in_polygon([(5, 5), (11, 5), (-1, -1)], SQUARE).tolist() == [True, False, False]
    ell = [(0, 0), (4, 0), (4, 1), (1, 1), (1, 4), (0, 4)]
    assert points_in_polygon([(0.5, 3), (3, 0.5), (3, 3)], ell).tolist() == [True, True, False]


def test_world_monitor_reports_changes_only():
    m = WorldMonitor([1, 2, 3], SQUARE, radius=0.25)
    assert m.update([(1, 1, 0), (3, 1, 0), (5, 5, 0)]) == []
    ev = m.update([(1, 1, 0), (1.4, 1, 0), (5, 5, 0)])
    assert [(k, ids) for k, ids, _ in ev] == [(SimEvent.CONTACT, [1, 2])] and "0.400 m" in ev[0][2]
    assert m.update([(1, 1, 0), (1.4, 1, 0), (5, 5, 0)]) == []          # still touching: no new event
    ev = m.update([(1, 1, 0), (3, 1, 0), (12, 5, 0)])
    assert sorted(k for k, _, _ in ev) == [SimEvent.CONTACT_END, SimEvent.LEFT_WORK_AREA]
    ev = m.update([(1, 1, 0), (3, 1, 0), (5, 5, 0)])
    assert [(k, ids) for k, ids, _ in ev] == [(SimEvent.ENTERED_WORK_AREA, [3])]
    assert m.contacts == 1


def test_event_kinds_match_the_message():
    assert not [n for n in vars(world_events) if n in ("CONTACT", "CONTACT_END", "LEFT_WORK_AREA", "ENTERED_WORK_AREA")]
    assert not [n for n in vars(faults) if n in ("MOTOR_POWER_CUT", "WHEEL_FREEZE", "SLIP_BURST", "DISPLACE",
                                                "DROP_COMMANDS", "DELAY_COMMANDS", "CLEAR")]


def test_radio_drop_fraction_is_seeded_and_delay_holds_messages():
    def sent(seed):
        r = RadioLink(seed)
        r.drop = 0.3
        for k in range(2000):
            r.submit(0.0, k)
        return r.due(0.0)
    a, b = sent(1), sent(1)
    assert a == b and abs(len(a) / 2000 - 0.7) < 0.04 and a == sorted(a)
    r = RadioLink(0)
    r.delay = 0.5
    r.submit(1.0, "x")
    assert r.due(1.4) == [] and r.due(1.5) == ["x"] and r.delivered == 1


def _injector():
    plant = BarrelPlant([(0, 0, 0), (2, 0, 0)])
    return plant, FaultInjector(plant, {1: RadioLink(0), 2: RadioLink(1)}, [1, 2])


def test_faults_act_on_the_plant_and_expire():
    plant, inj = _injector()
    inj.inject(0.0, 1, InjectFault.Request.MOTOR_POWER_CUT, duration=1.0)
    plant.set_command(0, 10, 10)
    plant.set_command(1, 10, 10)
    for _ in range(500):
        plant.step(0.001)
    assert plant.wheel_rate[0].tolist() == [0.0, 0.0] and (plant.wheel_rate[1] > 1).all()
    assert inj.tick(0.9) == [] and inj.tick(1.0) == ["barrel 1: motor power cut"]
    assert not plant.faults.motor_off.any()
    inj.inject(0.0, 2, InjectFault.Request.WHEEL_FREEZE, wheel=1)
    for _ in range(500):
        plant.step(0.001)
    assert plant.wheel_rate[1, 1] == 0.0 and plant.pose[1, 2] < -0.1      # pivots on the locked right wheel
    assert inj.inject(0.0, 2, InjectFault.Request.CLEAR) == "barrel 2: cleared 1 fault(s)" and not plant.faults.wheel_frozen.any()


def test_displace_slip_and_radio_faults():
    plant, inj = _injector()
    assert "displaced" in inj.inject(0.0, 2, InjectFault.Request.DISPLACE, pose=(5.0, 1.0, math.pi / 2))
    assert plant.pose[1].tolist() == [5.0, 1.0, math.pi / 2]
    inj.inject(0.0, 1, InjectFault.Request.SLIP_BURST, value=0.05, duration=0.5)
    assert plant.faults.slip_extra[0] == 0.05
    inj.inject(0.0, 1, InjectFault.Request.DROP_COMMANDS, value=1.0)
    inj.inject(0.0, 2, InjectFault.Request.DELAY_COMMANDS, value=2.0)
    assert inj.radios[1].drop == 1.0 and inj.radios[2].delay == 2.0
    inj.tick(0.5)
    assert plant.faults.slip_extra[0] == 0.0 and inj.radios[1].drop == 1.0
    inj.inject(1.0, 1, InjectFault.Request.CLEAR)
    assert inj.radios[1].drop == 0.0


@pytest.mark.parametrize("kw,text", [
    ({"barrel_id": 9, "kind": InjectFault.Request.MOTOR_POWER_CUT}, "barrel_id 9 is not simulated"),
    ({"barrel_id": 1, "kind": 42}, "kind 42 unknown"),
    ({"barrel_id": 1, "kind": InjectFault.Request.WHEEL_FREEZE, "wheel": 2}, "wheel must be 0 (left) or 1 (right)"),
    ({"barrel_id": 1, "kind": InjectFault.Request.DROP_COMMANDS, "value": 1.5}, "must be in [0, 1]"),
    ({"barrel_id": 1, "kind": InjectFault.Request.DELAY_COMMANDS, "value": math.nan}, "delay, s"),
    ({"barrel_id": 1, "kind": InjectFault.Request.SLIP_BURST, "value": -1.0}, "must be > 0"),
    ({"barrel_id": 1, "kind": InjectFault.Request.MOTOR_POWER_CUT, "duration": -1.0}, "duration must be"),
    ({"barrel_id": 1, "kind": InjectFault.Request.DISPLACE, "pose": (math.inf, 0, 0)}, "pose must be finite"),
])
def test_invalid_fault_requests_change_nothing(kw, text):
    plant, inj = _injector()
    before = plant.pose.copy()
    with pytest.raises(FaultError, match=text.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        inj.inject(0.0, **kw)
    assert np.array_equal(plant.pose, before) and inj.active == []
    assert not plant.faults.motor_off.any() and inj.radios[1].drop == 0.0
