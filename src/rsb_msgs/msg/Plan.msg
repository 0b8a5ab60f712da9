# Lead -> analysis, operator: the team's global plan (thesis chapter 3), validated. Latched;
# published once per new plan.

std_msgs/Header header         # stamp: the plan's start time t0 on the lead clock; frame_id: "map"
uint16[] barrel_ids            # ascending
nav_msgs/Path[] paths          # per barrel (same order): stamped map-frame poses, t0 + planned time
PlanarPose[] targets           # per barrel: the final pose of its path
float64 period                 # s, the command period the plan is cut into
uint8 time_law                 # BarrelCommand.TIME_LAW_* of every segment
float64 makespan               # s, until the last barrel arrives
float64 lower_bound            # s, the slowest barrel's path alone at max speed (no coordination)
float64 plan_time              # s of wall-clock time the planner took
uint32 combinations_tried      # priority combinations searched
uint16[] priority_first        # with priority_second: pairs (a, b) where a passes first
uint16[] priority_second
# independent validation of the sampled plan
float64 min_separation         # m, smallest centre distance of any pair
bool in_work_area
bool visibility_ok
bool speed_ok
