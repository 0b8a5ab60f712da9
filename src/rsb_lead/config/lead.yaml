# lead_node parameters (SI units). scripts/rsb run passes scenario and barrel_count.
lead_node:
  ros__parameters:
    scenario: ""                  # path of the scenario YAML (required)
    barrel_count: 0               # command the first N barrels of the scenario; 0 = all
    command_period: 5.0           # s, one command per barrel per period (thesis: 0.2 Hz)
    heartbeat_rate: 50.0          # Hz, RF heartbeat: 15 inside the barrels' 0.5 s timeout less 0.2 s of jitter (docs/reliability.md)
    ack_timeout: 0.25             # s, resend an unacknowledged command every ack_timeout (a BarrelStatus acknowledges)
    max_retransmissions: 12       # per command (3 s of resends at most, within its period)
    command_copies: 2             # copies of each transmission: a 30 %-loss radio loses both 9 % of the time, not 30 %
    diagnostics_rate: 1.0         # Hz, /diagnostics
    reenable_pulse: 0.5           # s, run-enable held off by /lead/resume before re-arming
    command_topic_prefix: ""      # "" sends on /barrel_N/command; "/radio" in simulation (sim_node's radio model)
    autostart: true               # deploy the scenario's goal as soon as sim time runs (else: the Deploy action)
    deviation_limit: 0.5          # m, a fix this far from the plan stops the team (global stop)
    final_tolerance: 0.05         # m, a barrel is placed when its fix is this close to its target
    max_corrections: 3            # correction rounds after the plan before the deployment fails
    association_gate: 0.5         # m, a detection is a barrel's fix within this distance of its prediction
    planner_mode: prioritized     # prioritized (one order of the barrels, repaired) | exhaustive (thesis 3.4.5, N <= 6)
    time_law: trapezoid           # cubic (thesis eq. 4-8) | trapezoid: how every segment is spread over its
                                  # duration, in the plan and in each BarrelCommand (rsb_common/time_law.py)
    guard_tolerance: 0.15         # m, after done: a barrel farther than this from its place is displaced (re-placed)
    guard_search_radius: 3.0      # m, after done: a lost barrel is looked for this far around its place
    guard_max_replacements: 3     # re-placements after one deployment; beyond that the lead only reports
    link_timeout: 4.0             # s without an authentic BarrelStatus (4 Hz): the barrel's radio link is lost;
                                  # stops a moving team, reported while the formation stands (docs/reliability.md)
    link_wait: 60.0               # s a deployment waits for every barrel's radio link before it starts (an authentic
                                  # status in this session and a matched command reader); then it fails, naming them
    lead_mode: stop               # a scenario with a lead block: stop (stand at each station) | drive (drive through,
                                  # stopping only where a step is under way; docs/moving-lead.md#driving-through)
    key_file: ""                  # required: the work zone's radio key (hex, mode 0600; docs/security.md)
