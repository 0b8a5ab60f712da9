"""In-process harness (thesis chapter 6 experiments): the simulator's plant and the barrels' LocalController stepped together without DDS, for Monte Carlo experiments.

The same BarrelPlant as sim_node and the same LocalController as barrel_node. Each plant row is
one barrel, so independent repeated runs are batched as rows of one vectorized plant. Every
control period each controller gets its encoder reading (counts converted to angles, as in
WheelState) and, when `heartbeat` is on, a valid heartbeat; its wheel commands then hold for the
physics steps until the next period.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from rsb_sim.dynamics import BarrelPlant, OdometryErrors, PlantParams


@dataclass
class Harness:
    poses: list
    controllers: list
    params: PlantParams = field(default_factory=PlantParams)
    errors: OdometryErrors = field(default_factory=OdometryErrors)
    physics_rate: float = 1000.0
    control_period: float = 0.05
    heartbeat: bool = True

    def __post_init__(self):
        if len(self.poses) != len(self.controllers):
            raise ValueError(f"{len(self.poses)} poses but {len(self.controllers)} controllers")
        self.plant = BarrelPlant(self.poses, self.params, self.errors)
        self.dt = 1.0 / self.physics_rate
        self.steps_per_control = round(self.control_period * self.physics_rate)
        if abs(self.steps_per_control * self.dt - self.control_period) > 1e-9:
            raise ValueError("control_period must be a whole number of physics steps")
        self.t = 0.0
        self._ticks = 0
        self._hb = 0

    def control_tick(self) -> None:
        """Run every controller once at the current time and latch its commands."""
        _, angles = self.plant.encoder_reading()
        self._hb += 1
        for k, ctl in enumerate(self.controllers):
            if self.heartbeat:
                ctl.on_heartbeat(self.t, self._hb, True, True)
            ctl.on_wheels(self.t, float(angles[k, 0]), float(angles[k, 1]))
            self.plant.set_command(k, *ctl.step(self.t))

    def run(self, duration: float, each_period=None) -> None:
        """Advance `duration` seconds; `each_period(harness)` is called before every control tick."""
        periods = round(duration / self.control_period)
        for _ in range(periods):
            if each_period is not None:
                each_period(self)
            self.control_tick()
            for _ in range(self.steps_per_control):
                self.plant.step(self.dt)
            self._ticks += 1
            self.t = self._ticks * self.control_period
