# One barrel's progress as the lead sees it (in LeadState and Deploy feedback).

uint8 GUARD_NONE = 0           # not placed yet: the formation guard does not watch it
uint8 GUARD_OK = 1             # placed, seen within guard_tolerance of its place in the latest scan
uint8 GUARD_DISPLACED = 2      # placed, seen farther than guard_tolerance from its place (re-placed by the lead)
uint8 GUARD_MISSING = 3        # placed, not seen in the latest scan (reported; the others hold)

uint16 barrel_id
PlanarPose fix                 # the lead's latest laser fix, map frame (x, y NaN: never seen)
float64 fix_age                # s since that fix (inf: never seen)
float64 progress               # 0..1, share of the barrel's planned path elapsed (0 without a plan)
float64 deviation              # m, latest fix to the planned position (NaN: no plan or no fix)
float64 final_error            # m, placed position to target after the deployment (NaN: not placed)
uint8 barrel_state             # BarrelStatus.STATE_* last reported by the barrel
uint32 fault_flags             # BarrelStatus.FAULT_* last reported
uint8 last_reject_reason       # BarrelStatus.REJECT_* of the barrel's last rejected command
string last_reject_detail
uint8 guard                    # GUARD_*: the formation guard's verdict after the deployment
float64 displacement           # m, latest fix to its place while guarded (NaN otherwise)
