# One barrel's progress as the lead sees it (in LeadState and Deploy feedback).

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
