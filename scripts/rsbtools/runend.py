"""When `rsb run` ends, in sim time: at --duration, or when the deployment ends plus a tail, within a cap from the plan's makespan.

Without a duration (no --duration and no `duration` key in the scenario) a deploying run ends
TAIL_S after the lead reports the deployment done, failed or stopped. If it never does, the run
ends at a cap:
- before the lead has published a plan: PLAN_TIMEOUT_BASE_S + PLAN_TIMEOUT_PER_BARREL_S per
  barrel after sim time 0 (identification nudges every barrel, up to three times, then the
  planner runs);
- once a plan is known: its start t0 + MAKESPAN_FACTOR x makespan + CORRECTION_ALLOWANCE_S
  (the lead's final corrections: up to three rounds of a 4-s move and 1 s settling);
- with a lead that drives the shoulder (one plan per station): PLAN_TIMEOUT_BASE_S + MAKESPAN_FACTOR x
  the stationed plan's duration + CORRECTION_ALLOWANCE_S per station, from sim time 0.
Never later than ABSOLUTE_LIMIT_S. `--idle` and `--stay` runs without a duration run until
Ctrl-C/SIGTERM, at most ABSOLUTE_LIMIT_S. With a duration, the run ends there at the latest.
"""
from __future__ import annotations

TAIL_S = 3.0                      # s of sim time recorded after the deployment ended
PLAN_TIMEOUT_BASE_S = 60.0        # s of sim time for the first complete scan and the planner
PLAN_TIMEOUT_PER_BARREL_S = 10.0  # s of sim time per barrel for its identification nudges
MAKESPAN_FACTOR = 1.5             # the plan's makespan times this, for execution
CORRECTION_ALLOWANCE_S = 20.0     # s of sim time for the final corrections
ABSOLUTE_LIMIT_S = 1800.0         # s of sim time: no run without a duration goes on longer

ENDED_PHASES = ("done", "failed", "stopped")


class RunEnd:
    """The end of one run in sim time; fed the lead's plan and state, asked `due(now)`."""

    def __init__(self, barrels: int, duration: float | None = None, idle: bool = False, stay: bool = False,
                 stationed: tuple[float, int] | None = None):
        """stationed: (planned duration s, stations) of a lead that drives the shoulder."""
        self.barrels, self.duration, self.idle, self.stay = barrels, duration, idle, stay
        self.stationed = stationed
        self.plan: tuple[float, float] | None = None   # (t0, makespan) of the latest plan
        self.ended_at: float | None = None             # sim time the deployment ended (not in idle/stay runs)
        self.ended_phase: str | None = None
        self._last_phase: str | None = None

    def plan_timeout(self) -> float:
        return PLAN_TIMEOUT_BASE_S + PLAN_TIMEOUT_PER_BARREL_S * self.barrels

    def cap(self) -> float:
        """Latest end in sim time while the deployment has not ended."""
        if self.duration is not None:
            return self.duration
        if self.idle or self.stay:
            return ABSOLUTE_LIMIT_S
        if self.stationed is not None:
            planned, stations = self.stationed
            return min(ABSOLUTE_LIMIT_S, PLAN_TIMEOUT_BASE_S + MAKESPAN_FACTOR * planned
                       + CORRECTION_ALLOWANCE_S * stations)
        if self.plan is None:
            return min(ABSOLUTE_LIMIT_S, self.plan_timeout())
        t0, makespan = self.plan
        return min(ABSOLUTE_LIMIT_S, t0 + MAKESPAN_FACTOR * makespan + CORRECTION_ALLOWANCE_S)

    def on_plan(self, t0: float, makespan: float) -> None:
        self.plan = (float(t0), float(makespan))

    def on_state(self, phase: str, now: float, reason: str = "") -> str | None:
        """The lead's latest state (it repeats it periodically; a deployment ends where the phase changes to done,
        failed or stopped); returns a line to log, if any."""
        last, self._last_phase = self._last_phase, phase
        if self.idle or self.ended_at is not None or phase not in ENDED_PHASES or phase == last:
            return None
        if self.stay:
            until = f"to {self.duration:g} s" if self.duration is not None else \
                f"until Ctrl-C (at most {ABSOLUTE_LIMIT_S:g} s)"
            return f"deployment {phase} at {now:.1f} s sim time; running on {until}"
        self.ended_at, self.ended_phase = now, phase
        return f"deployment {phase} at {now:.1f} s sim time" + (f": {reason}" if reason else "") + \
            f"; stopping in {TAIL_S:g} s"

    def end(self) -> float:
        """Sim time at which the run ends as things stand."""
        if self.ended_at is not None:
            return min(self.ended_at + TAIL_S, self.cap()) if self.duration is not None else self.ended_at + TAIL_S
        return self.cap()

    def due(self, now: float | None) -> bool:
        return now is not None and now >= self.end()

    def why(self) -> str:
        """Why the run ended (after due() said so)."""
        if self.ended_at is not None:
            return f"deployment {self.ended_phase}"
        if self.duration is not None:
            return f"duration {self.duration:g} s reached"
        if self.idle or self.stay:
            return f"absolute limit {ABSOLUTE_LIMIT_S:g} s reached"
        if self.plan is None:
            return (f"no plan after {self.cap():g} s (identification and planning allowance: "
                    f"{PLAN_TIMEOUT_BASE_S:g} s + {PLAN_TIMEOUT_PER_BARREL_S:g} s per barrel)")
        return (f"cap {self.cap():.1f} s reached (plan start {self.plan[0]:.1f} s + {MAKESPAN_FACTOR:g} x makespan "
                f"{self.plan[1]:.1f} s + {CORRECTION_ALLOWANCE_S:g} s for corrections)")
