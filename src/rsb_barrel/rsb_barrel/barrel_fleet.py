"""barrel_fleet: many barrels' LocalControllers in one process and one executor, for simulation (thesis 4.3: the same local controller per barrel).

The same BarrelPorts as barrel_node (the controller, its command checks, heartbeat watchdog and
topics per barrel); one heartbeat subscription and one control timer serve them all, so N barrels
cost one process and one 20 Hz timer instead of N. A real barrel runs barrel_node on its own
computer; this executable exists because 2 cores cannot hold 20 barrel_node processes at 20 Hz.
"""
from __future__ import annotations

from rclpy.node import Node

from rsb_common.ros_adapter import ParameterInvalid, run_node

from .barrel_node import BarrelPorts, LatencyLog, barrel_params, check_barrel_id, create_timers, radio_key


class BarrelFleet(Node):
    def __init__(self, name: str = "barrel_fleet"):
        super().__init__(name)
        p = barrel_params(self, {"barrel_ids": [0]})
        ids = [check_barrel_id(int(i)) for i in p["barrel_ids"]]
        if len(set(ids)) != len(ids):
            raise ParameterInvalid(f"barrel_ids has duplicates: {ids}")
        key = radio_key(self, p["key_file"])
        latency = LatencyLog()      # one log for the process: its diagnostics summarise every barrel's commands
        self.ports = [BarrelPorts(self, i, p, key, latency) for i in ids]
        create_timers(self, p, self.ports)
        self.get_logger().info(f"{len(ids)} barrels up in one process ({ids[0]}..{ids[-1]}): {p['scheme']} scheme, "
                               f"control {1 / p['control_period']:.0f} Hz, heartbeat timeout {p['heartbeat_timeout']} s")


def main(args=None) -> int:
    # Not on rclpy's EventsExecutor (half the cost per callback): in Jazzy it fails on sim-time timers
    # ("SystemError: null argument to internal routine" in spin_once, seen 2026-12-21).
    return run_node(BarrelFleet, args, name="barrel_fleet")
