"""An observer of a run on the multi-host bed, started by tests/test_multihost.py inside the simulator's namespace.

argv: DOMAIN_ID BARRELS. It answers one JSON line per request line on stdin:
- "moving K": waits until the lead executes its plan with barrel K moving; answers the sim time then;
- "now": answers the newest sim time heard (a lower bound of the sim time at the moment of the request).
"""
from __future__ import annotations

import json
import sys


def main() -> int:
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    from rsb_common import topics
    from rsb_msgs.msg import BarrelStatus, LeadState

    from runhelpers import Operator

    domain_id, barrels = int(sys.argv[1]), int(sys.argv[2])
    op = Operator(domain_id, barrels)
    clock = {"t": 0.0}
    op.node.create_subscription(Clock, topics.CLOCK, lambda m: clock.__setitem__(
        "t", m.clock.sec + 1e-9 * m.clock.nanosec), QoSProfile(depth=10))

    def moving(k):
        return (op.state is not None and op.state.phase == LeadState.PHASE_EXECUTE
                and k in op.status and op.status[k].state == BarrelStatus.STATE_MOVING)

    print(json.dumps({"ready": True}), flush=True)
    try:
        for line in sys.stdin:
            req, *arg = line.split()
            if req == "moving":
                k = int(arg[0])
                ok = op.spin_until(lambda k=k: moving(k))
                print(json.dumps({"ok": ok, "t": clock["t"]}), flush=True)
            elif req == "now":
                op.spin_until(lambda: False, 0.01)      # take what has arrived
                print(json.dumps({"ok": True, "t": clock["t"]}), flush=True)
            else:
                print(json.dumps({"ok": False, "error": f"unknown request {req!r}"}), flush=True)
    finally:
        op.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
