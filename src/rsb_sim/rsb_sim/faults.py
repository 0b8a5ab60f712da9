"""Fault injection into the simulator : motor power cut, frozen wheel, slip burst, displacement, radio loss and delay.

ROS-free; sim_node's /sim/inject_fault service calls FaultInjector.inject and its clock calls
tick. A fault with a duration ends by itself; InjectFault.Request.CLEAR ends every fault of a barrel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

from rsb_msgs.srv import InjectFault

_K = InjectFault.Request   # the fault kinds of rsb_msgs/srv/InjectFault
NAMES = {_K.MOTOR_POWER_CUT: "motor power cut", _K.WHEEL_FREEZE: "wheel frozen", _K.SLIP_BURST: "slip burst",
         _K.DISPLACE: "displaced", _K.DROP_COMMANDS: "radio drops commands",
         _K.DELAY_COMMANDS: "radio delays commands", _K.CLEAR: "clear"}


# kind -> (RadioLink attribute, valid value, the rule as said when not, what is done)
_RADIO_FAULTS = {
    _K.DROP_COMMANDS: ("drop", lambda v: 0.0 <= v <= 1.0, "value (fraction of commands dropped) must be in [0, 1]",
                    "radio drops {:.0%} of commands"),
    _K.DELAY_COMMANDS: ("delay", lambda v: v >= 0.0, "value (delay, s) must be a finite number >= 0",
                     "radio delays commands by {:g} s"),
}


def _less_slip(slip, k: int, value: float) -> None:
    slip[k] = max(0.0, slip[k] - value)


class FaultError(ValueError):
    """The request is invalid; nothing was changed."""


@dataclass
class _Active:
    barrel_id: int
    kind: int
    until: float | None
    undo: object
    text: str


class FaultInjector:
    def __init__(self, plant, radios: dict, ids):
        self.plant, self.radios = plant, radios
        self.index = {int(i): k for k, i in enumerate(ids)}
        self.active: list[_Active] = []

    def inject(self, now: float, barrel_id: int, kind: int, wheel: int = 0, value: float = 0.0,
               duration: float = 0.0, pose=(0.0, 0.0, 0.0)) -> str:
        """Apply a fault; return what was done. Raises FaultError naming the bad field."""
        if barrel_id not in self.index:
            raise FaultError(f"barrel_id {barrel_id} is not simulated (barrels: {sorted(self.index)})")
        if kind not in NAMES:
            raise FaultError(f"kind {kind} unknown (1..{len(NAMES)})")
        if not (math.isfinite(duration) and duration >= 0):
            raise FaultError(f"duration must be a finite number >= 0 s, got {duration}")
        k = self.index[barrel_id]
        f, radio = self.plant.faults, self.radios.get(barrel_id)
        if kind == _K.CLEAR:
            ended = [a for a in self.active if a.barrel_id == barrel_id]
            for a in ended:
                self._end(a)
            return f"barrel {barrel_id}: cleared {len(ended)} fault(s)"
        if kind == _K.DISPLACE:
            if not all(math.isfinite(v) for v in pose):
                raise FaultError(f"pose must be finite, got {tuple(pose)}")
            old = tuple(float(v) for v in self.plant.pose[k])
            self.plant.displace(k, pose)
            return (f"barrel {barrel_id} displaced from ({old[0]:.2f}, {old[1]:.2f}, {old[2]:.2f}) "
                    f"to ({pose[0]:.2f}, {pose[1]:.2f}, {pose[2]:.2f})")
        if kind == _K.MOTOR_POWER_CUT:
            f.motor_off[k] = True
            undo = partial(f.motor_off.__setitem__, k, False)
            text = f"barrel {barrel_id}: motor power cut"
        elif kind == _K.WHEEL_FREEZE:
            if wheel not in (0, 1):
                raise FaultError(f"wheel must be 0 (left) or 1 (right), got {wheel}")
            f.wheel_frozen[k, wheel] = True
            undo = partial(f.wheel_frozen.__setitem__, (k, wheel), False)
            text = f"barrel {barrel_id}: {'left' if wheel == 0 else 'right'} wheel frozen"
        elif kind == _K.SLIP_BURST:
            if not (math.isfinite(value) and value > 0):
                raise FaultError(f"value (slip, m per sqrt(m)) must be > 0, got {value}")
            f.slip_extra[k] += value
            undo = partial(_less_slip, f.slip_extra, k, value)
            text = f"barrel {barrel_id}: slip burst of {value:g} m/sqrt(m)"
        else:  # _K.DROP_COMMANDS or _K.DELAY_COMMANDS: the radio link's loss fraction or delay
            attr, valid, rule, done = _RADIO_FAULTS[kind]
            if not (math.isfinite(value) and valid(value)):
                raise FaultError(f"{rule}, got {value}")
            if radio is None:
                raise FaultError("the radio link is not simulated (sim_node radio_relay is false)")
            setattr(radio, attr, value)
            undo = partial(setattr, radio, attr, 0.0)
            text = f"barrel {barrel_id}: " + done.format(value)
        until = now + duration if duration > 0 else None
        self.active.append(_Active(barrel_id, kind, until, undo, text))
        return text + (f" for {duration:g} s" if until is not None else " until cleared")

    def _end(self, a: _Active) -> None:
        a.undo()
        self.active.remove(a)

    def tick(self, now: float) -> list[str]:
        """End the faults whose duration has elapsed; return their descriptions."""
        ended = [a for a in self.active if a.until is not None and now >= a.until]
        for a in ended:
            self._end(a)
        return [a.text for a in ended]
