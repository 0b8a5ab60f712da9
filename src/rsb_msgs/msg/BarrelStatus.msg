# Barrel -> lead: acknowledgement of commands, controller state, odometry and faults.

uint8 STATE_IDLE = 0           # no segment, waiting for a command
uint8 STATE_HOLDING = 1        # holding position on a HOLD command
uint8 STATE_MOVING = 2         # executing a MOVE or TURN_IN_PLACE segment
uint8 STATE_STOPPED = 3        # motors off: STOP command or heartbeat lost (latched)
uint8 STATE_FAULT = 4          # local fault (see fault_flags), motors off until re-enabled

uint8 REJECT_NONE = 0
uint8 REJECT_INTEGRITY = 1     # crc32 mismatch
uint8 REJECT_WRONG_ID = 2      # barrel_id is not ours
uint8 REJECT_STALE_SEQ = 3     # seq lower than the last accepted one
uint8 REJECT_DUPLICATE_SEQ = 4 # seq equal to the last accepted one
uint8 REJECT_NOT_FINITE = 5    # a NaN or infinite field
uint8 REJECT_OUT_OF_RANGE = 6  # a field outside its allowed range (duration, mode, waypoint distance ...)
uint8 REJECT_NOT_ENABLED = 7   # motion commanded while run-enable is off
uint8 REJECT_AUTHENTICATION = 8 # mac does not verify: forged, or made with another work zone's key
uint8 REJECT_REPLAY = 9        # authentic but old: an earlier session, a previous boot, a heartbeat counter not newer
uint8 REJECT_NO_KEY = 10       # this barrel has no radio key: it accepts nothing and never arms

uint32 FAULT_HEARTBEAT_LOST = 1   # no valid heartbeat within the timeout
uint32 FAULT_DISCREPANCY = 2      # odometry and lead's measured pose disagree (thesis 2.3.1)
uint32 FAULT_WHEEL_STATE_STALE = 4 # no encoder reading within the timeout
uint32 FAULT_RUN_DISABLED = 8     # the lead's heartbeat has run_enable = false
uint32 FAULT_NO_KEY = 16          # no radio key loaded: the barrel refuses to arm

std_msgs/Header header
uint16 barrel_id
uint32 last_accepted_seq       # 0 before the first accepted command
uint32 last_rejected_seq       # 0 before the first rejected command
uint8 last_reject_reason       # REJECT_*
string last_reject_detail      # human-readable reason of the last rejection
uint8 state                    # STATE_*
PlanarPose odom_pose           # dead-reckoned pose, map frame
uint32 fault_flags             # bitwise OR of FAULT_*
uint64 boot_id                 # random, drawn at this barrel's start; every command must name it
uint64 session                 # the lead session whose seq numbers last_accepted_seq counts (0: none yet)
uint32 commands_rejected       # commands rejected since start, for any reason
uint32 heartbeats_rejected     # heartbeats rejected since start: corrupt, forged or replayed
uint32 auth_rejected           # of both: forged (REJECT_AUTHENTICATION) or replayed (REJECT_REPLAY, REJECT_STALE_SEQ)
uint8[16] mac                  # HMAC-SHA256 under the work zone's key over every other field, first 16 bytes
