"""The in-process harness: the simulator's plant and the barrels' LocalController, stepped without DDS."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_barrel import local_controller as lc
from rsb_barrel.command_check import command_record
from rsb_barrel.local_controller import ControllerConfig, LocalController
from rsb_common.integrity import seal_command
from rsb_experiments.harness import Harness
from rsb_msgs.msg import BarrelCommand, BarrelStatus


def command(barrel_id, seq, mode, pose):
    return command_record(barrel_id, seq, mode, pose, pose, duration=5.0)


def harness(n=3):
    poses = [(float(i), 2.0 * i, 0.1 * i) for i in range(n)]
    return Harness(poses, [LocalController(ControllerConfig(barrel_id=i + 1)) for i in range(n)]), poses


def test_controller_keeps_no_copy_of_the_barrel_status_constants():
    assert [n for n in vars(lc) if n.startswith(("STATE_", "FAULT_"))] == []


def test_hold_keeps_every_barrel_in_place():
    h, poses = harness()
    h.run(0.1)
    for k, ctl in enumerate(h.controllers):
        assert ctl.on_command(h.t, command(k + 1, 1, BarrelCommand.MODE_HOLD, poses[k])).accepted
    h.run(5.0)
    assert h.plant.pose == pytest.approx(np.array(poses), abs=1e-9)
    assert all(c.state == BarrelStatus.STATE_HOLDING and c.fault_flags == 0 for c in h.controllers)


def test_hold_pulls_a_pushed_wheel_back():
    h, poses = harness(1)
    h.run(0.1)
    h.controllers[0].on_command(h.t, command(1, 1, BarrelCommand.MODE_HOLD, poses[0]))
    h.run(0.1)
    setpoint = np.array(h.controllers[0].hold_setpoint)
    h.plant.wheel_rate[0] = (3.0, -2.0)            # a push
    h.run(0.2)
    assert np.abs(h.plant.wheel_angle[0] - setpoint).max() > 0.02     # disturbed
    h.run(3.0)
    assert np.abs(h.plant.wheel_angle[0] - setpoint).max() < 0.02
    assert np.abs(h.plant.wheel_rate[0]).max() < 0.01     # at most a slow integer-PID hunt


def test_rejected_move_moves_nothing():
    h, poses = harness(1)
    h.run(0.1)
    far = command(1, 1, BarrelCommand.MODE_MOVE, poses[0])
    far.waypoint.x += 5.0                       # beyond max_segment_distance (3 m)
    v = h.controllers[0].on_command(h.t, seal_command(far))
    assert not v.accepted and v.reason == BarrelStatus.REJECT_OUT_OF_RANGE and "limit 3 m" in v.detail
    h.run(2.0)
    assert h.plant.pose[0] == pytest.approx(poses[0]) and h.controllers[0].state == BarrelStatus.STATE_IDLE
    assert h.controllers[0].last_accepted_seq == 0 and h.controllers[0].last_rejected_seq == 1


def test_heartbeat_loss_cuts_the_motors():
    h, poses = harness(1)
    h.run(0.1)
    h.controllers[0].on_command(h.t, command(1, 1, BarrelCommand.MODE_HOLD, poses[0]))
    h.heartbeat = False
    h.run(0.45)
    assert h.controllers[0].state == BarrelStatus.STATE_HOLDING
    h.run(0.1)
    ctl = h.controllers[0]
    assert ctl.state == BarrelStatus.STATE_STOPPED and ctl.fault_flags & BarrelStatus.FAULT_HEARTBEAT_LOST
    assert ctl.step(h.t) == (0, 0)


def test_rows_are_independent_runs():
    """A barrel gives the same trajectory alone and as one row of a batch."""
    def pushed(n):
        h, poses = harness(n)
        h.run(0.1)
        for k, ctl in enumerate(h.controllers):
            ctl.on_command(h.t, command(k + 1, 1, BarrelCommand.MODE_HOLD, poses[k]))
        h.plant.wheel_rate[:] = (2.0, 1.0)
        h.run(1.0)
        return h.plant.pose[0].copy(), h.plant.wheel_angle[0].copy()
    alone, batch = pushed(1), pushed(4)
    assert np.allclose(alone[0], batch[0], rtol=0, atol=1e-12) and np.allclose(alone[1], batch[1], rtol=0, atol=1e-12)


def _moving_barrel(scheme="revised"):
    ctl = LocalController(ControllerConfig(barrel_id=1, scheme=scheme))
    h = Harness([(0.0, 0.0, 0.0)], [ctl])
    h.run(0.1)
    assert ctl.on_command(h.t, command_record(1, 1, BarrelCommand.MODE_MOVE, (0, 0, 0), (1.0, 1.0, 0.0), 5.0)).accepted
    h.run(2.0)                                           # mid-segment, full speed
    assert ctl.state == BarrelStatus.STATE_MOVING and np.abs(h.plant.wheel_rate[0]).min() > 1.0
    return h, ctl


@pytest.mark.parametrize("scheme", ["original", "revised", "tracking"])
def test_heartbeat_loss_during_a_move_stops_within_timeout_plus_one_cycle(scheme):
    """The last heartbeat arrives at t_h; from t_h + timeout + one control period on, the H-bridge inputs are 0,
    and stay 0 (latched) when heartbeats return, until the lead re-arms (run-enable off, then on)."""
    h, ctl = _moving_barrel(scheme)
    t_h = h.t - h.control_period                         # the harness fed a heartbeat at every tick so far
    h.heartbeat = False
    cmds = []
    # before each tick the plant still holds the inputs latched at the previous tick, one period earlier
    h.run(1.2, each_period=lambda hh: cmds.append((hh.t - hh.control_period, *hh.plant.command[0])))
    limit = t_h + ctl.cfg.heartbeat_timeout + ctl.cfg.control_period
    assert all(left == right == 0 for t, left, right in cmds if t >= limit - 1e-9)
    assert any(left != 0 or right != 0 for t, left, right in cmds if t < t_h + ctl.cfg.heartbeat_timeout - 1e-9)
    assert ctl.state == BarrelStatus.STATE_STOPPED and ctl.fault_flags & BarrelStatus.FAULT_HEARTBEAT_LOST
    h.heartbeat = True                                   # heartbeats again: still latched
    h.run(1.0)
    assert h.plant.command[0].tolist() == [0, 0] and np.abs(h.plant.wheel_rate[0]).max() < 1e-9


@pytest.mark.parametrize("change", [
    {"barrel_id": 2}, {"seq": 1}, {"seq": 0}, {"waypoint.x": float("nan")}, {"duration": float("inf")},
    {"waypoint.x": 4.0}, {"mode": 9}, {"tamper": True},
])
def test_rejected_commands_leave_the_motors_at_zero(change):
    """An idle barrel (last accepted seq 1, a STOP) gets a bad MOVE: rejected, inputs stay 0, nothing moves."""
    ctl = LocalController(ControllerConfig(barrel_id=1))
    h = Harness([(0.0, 0.0, 0.0)], [ctl])
    h.run(0.1)
    assert ctl.on_command(h.t, command_record(1, 1, BarrelCommand.MODE_STOP, (0, 0, 0))).accepted
    bad = command_record(1, 2, BarrelCommand.MODE_MOVE, (0, 0, 0), (1.0, 1.0, 0.0), 5.0)
    for k, v in change.items():
        if k == "tamper":
            bad.waypoint.y = 1.2                         # changed after sealing: integrity fails
            continue
        obj, _, attr = k.rpartition(".")
        setattr(getattr(bad, obj) if obj else bad, attr, v)
        bad = seal_command(bad)
    assert not ctl.on_command(h.t, bad).accepted
    outputs = []
    h.run(3.0, each_period=lambda hh: outputs.append(tuple(hh.plant.command[0])))
    assert set(outputs) == {(0, 0)} and h.plant.pose[0].tolist() == [0.0, 0.0, 0.0]
    assert ctl.state == BarrelStatus.STATE_STOPPED and ctl.last_accepted_seq == 1


def test_relative_nudge_moves_in_the_barrels_frame_without_a_fix():
    """Identification at start: a relative MOVE of 0.2 m drives along the barrel's own heading, keeps its odometry
    (no reset to the ignored measured pose) and does not count as a fix: the next map-frame command far from the
    odometry raises no discrepancy fault."""
    ctl = LocalController(ControllerConfig(barrel_id=1))
    h = Harness([(3.0, 4.0, 1.0)], [ctl])
    h.run(0.1)
    nudge = command_record(1, 1, BarrelCommand.MODE_MOVE, (99.0, 99.0, 0.0), (0.2, 0.0, 0.0), 3.0, relative=True)
    assert ctl.on_command(h.t, nudge).accepted
    h.run(4.0)
    moved = h.plant.pose[0, :2] - (3.0, 4.0)
    assert np.hypot(*moved) == pytest.approx(0.2, abs=0.02)
    assert math.atan2(moved[1], moved[0]) == pytest.approx(1.0, abs=0.1)        # along its own heading
    assert np.hypot(*ctl.odom.pose[:2]) == pytest.approx(0.2, abs=0.02)          # odometry frame kept (from 0, 0)
    fix = command_record(1, 2, BarrelCommand.MODE_HOLD, tuple(h.plant.pose[0]))
    assert ctl.on_command(h.t, fix).accepted and not ctl.fault_flags & BarrelStatus.FAULT_DISCREPANCY


def test_parameter_fields_are_the_scalar_controller_fields():
    """barrel_node and the experiments pass exactly these ControllerConfig fields from barrel.yaml."""
    from dataclasses import fields
    assert set(lc.PARAMETERS) == {f.name for f in fields(ControllerConfig)} - {"barrel_id", "tracking", "limits"}
