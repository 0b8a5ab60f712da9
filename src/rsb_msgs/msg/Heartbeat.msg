# Lead -> all barrels: the RF heartbeat (thesis 2.3.1). Without a valid heartbeat for the
# configured timeout a barrel sets its motors to zero and stays latched until re-enabled.

std_msgs/Header header
uint64 session                 # the lead's session (as in BarrelCommand.session)
uint32 counter                 # increments by one per heartbeat; a counter not newer within the session is a replay
bool run_enable                # false: global stop, every barrel cuts motor power
uint32 crc32                   # CRC-32 (IEEE) over header, session, counter and run_enable, see rsb_common.integrity
uint8[16] mac                  # HMAC-SHA256 under the work zone's key over every other field, first 16 bytes
