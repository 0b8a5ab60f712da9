# Lead -> one barrel: the lead's measured pose of the barrel and the next segment to drive
# (thesis 2.3.1 and 4.1). Sent every broadcast period (default 5 s, 0.2 Hz) and retransmitted
# until BarrelStatus.last_accepted_seq acknowledges it. Authenticated: see docs/security.md.

uint8 MODE_STOP = 0            # motors to zero now, discard any segment
uint8 MODE_HOLD = 1            # stay where you are (reset pose, no motion)
uint8 MODE_MOVE = 2            # drive the local trajectory to the waypoint in `duration`
uint8 MODE_TURN_IN_PLACE = 3   # rotate in place to waypoint.yaw in `duration`

uint8 TIME_LAW_CUBIC = 0       # the thesis's eq. 4-8: peak speed 1.5 x the mean
uint8 TIME_LAW_TRAPEZOID = 1   # accelerate over the first 10 % of `duration`, cruise, brake over the last 10 %:
                               # peak speed 1.11 x the mean (rsb_common.time_law)

std_msgs/Header header         # stamp: lead clock when issued; frame_id: "map"
uint16 barrel_id               # addressee, 1..65535 (0 is never valid)
uint64 session                 # the lead's session: its start time, ns since the epoch (a newer session wins)
uint64 barrel_boot             # the addressee's boot id (BarrelStatus.boot_id): a previous boot's command is a replay
uint32 seq                     # per-barrel sequence number within the session, strictly increasing from 1
PlanarPose measured_pose       # barrel pose measured by the lead's laser, map frame
builtin_interfaces/Time measured_stamp  # the instant measured_pose is of (lead clock). The barrel carries it to the
                               # command's arrival by its own odometry since then; 0: of the arrival (not carried)
PlanarPose waypoint            # segment goal, map frame
bool use_waypoint_yaw          # true: final heading waypoint.yaw is imposed (order-3 path, eq. 4-7)
bool relative                  # true: no lead fix (identification at start): measured_pose is ignored, the barrel
                               # keeps its odometry (no reset, no discrepancy check) and waypoint is in its own
                               # frame {R} (x forward, y left, yaw relative)
bool reset_pose                # true: measured_pose replaces the odometry without the discrepancy check (the lead
                               # re-placing a barrel it saw displaced, e.g. struck); never with relative
float64 duration               # s, time allotted to the segment (> 0 for MOVE/TURN_IN_PLACE)
uint8 mode                     # MODE_*
uint8 time_law                 # TIME_LAW_*: how the segment's path (or turn) is spread over `duration`
uint32 crc32                   # CRC-32 (IEEE) over every field but crc32 and mac (link errors), rsb_common.integrity
uint8[16] mac                  # HMAC-SHA256 under the work zone's key over every other field, first 16 bytes
