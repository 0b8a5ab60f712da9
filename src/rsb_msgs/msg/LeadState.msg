# Lead -> operator, scripts/rsb run, analysis: the deployment's phase and every barrel's progress.
# Latched (transient local); published on every phase change and at diagnostics_rate.

uint8 PHASE_IDLE = 0           # no deployment yet
uint8 PHASE_IDENTIFY = 1       # nudging barrels one by one to tell them apart (thesis 6.3)
uint8 PHASE_PLAN = 2           # the global plan is being computed in the worker
uint8 PHASE_EXECUTE = 3        # segments sent every command period
uint8 PHASE_CORRECT = 4        # final corrections toward the targets
uint8 PHASE_DONE = 5           # every barrel placed within final_tolerance
uint8 PHASE_FAILED = 6         # the goal could not be reached (reason says why); nothing moves
uint8 PHASE_STOPPED = 7        # global stop: run-enable off (deviation, lost barrel, fault, operator, cancel)
uint8 PHASE_REPLACE = 8        # after done: a displaced barrel is nudged for its heading, then re-planned to its place

std_msgs/Header header         # stamp: lead clock; frame_id: "map"
uint8 phase                    # PHASE_*
string reason                  # why this phase was entered ('' on the normal path)
bool run_enable                # the heartbeat's run-enable as sent
bool has_plan                  # a plan is in force; plan_start is its t0
builtin_interfaces/Time plan_start
float64 max_deviation          # m, largest fix-to-plan distance of this deployment so far
uint16 limiting_barrel         # the barrel that currently holds the deployment up (0: none); see limiting_reason
string limiting_reason         # why: nudged for identification, sets the makespan, largest deviation, farthest from its target
BarrelProgress[] barrels       # ascending barrel_id
