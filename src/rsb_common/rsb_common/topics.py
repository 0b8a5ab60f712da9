"""The node graph's topic table: names, types, publishers, subscribers, rates and QoS (README "Topics").

ROS-free: nodes, the recorder, the tests and the README table all read this one table.
"""
from __future__ import annotations

from dataclasses import dataclass

# QoS profiles by name. Values are ROS 2 policy names; rsb_common.ros_qos converts them.
QOS = {
    # Commands, states, statuses: reliable, volatile, keep the last 10.
    "reliable": {"reliability": "reliable", "durability": "volatile", "history": "keep_last", "depth": 10},
    # Sensor streams (rclpy qos_profile_sensor_data): best effort, keep the last 5.
    "sensor": {"reliability": "best_effort", "durability": "volatile", "history": "keep_last", "depth": 5},
    # Events: reliable with a deeper queue, none may be lost in a burst.
    "events": {"reliability": "reliable", "durability": "volatile", "history": "keep_last", "depth": 100},
    # The RF heartbeat: only the newest one matters, a lost one is simply late.
    "heartbeat": {"reliability": "best_effort", "durability": "volatile", "history": "keep_last", "depth": 1},
    # A barrel's command reader: best effort, so that one lost command does not hold the next ones back until it is
    # repaired (a reliable reader delivers in order: over a radio losing 30 %, seconds). The lead resends a command
    # until the barrel's status acknowledges it (rsb_lead.command_link), and its writer stays reliable for every
    # other reader (recorder, the sim's radio model).
    "radio_command": {"reliability": "best_effort", "durability": "volatile", "history": "keep_last", "depth": 200},
    # The lead's readers of a barrel's odometry and status: the newest one is what counts, and a reliable reader would
    # hold every later one back until a lost one is repaired (the heading estimate lagged by seconds; a status held
    # 3 s behind a repair once made the lead stop the team for a lost link). Both writers stay reliable.
    "radio_stream": {"reliability": "best_effort", "durability": "volatile", "history": "keep_last", "depth": 5},
    # Latched state: the newest value reaches late joiners too (the plan, the deployment's phase).
    "latched": {"reliability": "reliable", "durability": "transient_local", "history": "keep_last", "depth": 1},
}

# Queue depth of the radio's readers and relay (barrel commands and heartbeats): a stranger's flood shares these
# queues with the lead's messages, and the topics' default depths would let it push the lead's out before they
# are taken (tests/test_faults.py floods at 1 kHz).
RADIO_QUEUE_DEPTH = 200

HEARTBEAT = "/rsb/heartbeat"
CLOCK = "/clock"
SCAN = "/scan"
GROUND_TRUTH = "/sim/ground_truth"
MARKERS = "/sim/markers"
DIAGNOSTICS = "/diagnostics"
SIM_EVENTS = "/sim/events"
SIM_START_SERVICE = "/sim/start"
SIM_FAULT_SERVICE = "/sim/inject_fault"
RADIO_PREFIX = "/radio"        # simulation: the lead sends here, sim_node's radio model delivers
LEAD_PLAN = "/lead/plan"
LEAD_STATE = "/lead/state"
LEAD_FIXES = "/lead/fixes"
LEAD_MARKERS = "/lead/markers"
LEAD_SCENE = "/lead/scene"
LEAD_DEPLOY_ACTION = "/lead/deploy"          # rsb_msgs/action/Deploy: deploy, retrieve or given targets
LEAD_LOADER_ACTION = "/lead/loader"          # rsb_msgs/action/Load: the lead base's loader (goal.moving_zone)
LEAD_STOP_SERVICE = "/lead/stop"             # std_srvs/Trigger: global stop, run-enable off at once
LEAD_RESUME_SERVICE = "/lead/resume"         # std_srvs/Trigger: re-arm (run-enable off for a pulse, then on)
LEAD_GOAL_POSE = "/lead/goal_pose"           # a moving lead: where its base drives next (x on its shoulder line)
LEAD_TWIST = "/lead/twist"                   # a moving lead: its base's wheel speed and gyro rate, with each pose
LEAD_POSE = "/lead/pose"                     # a moving lead: its own localization (GNSS and odometry)
SIM_LEAD_TRUTH = "/sim/lead/ground_truth"    # a moving lead: its true pose (simulation)
LEAD_LOCALIZED = "/lead/localized_pose"      # a moving lead: its own pose as it localized itself at each station

MAP_FRAME = "map"
LASER_FRAME = "laser"
LEAD_FRAME = "lead/base_link"


def barrel_ns(barrel_id: int) -> str:
    return f"/barrel_{int(barrel_id)}"


def barrel_topic(barrel_id: int, leaf: str) -> str:
    """Per-barrel topic, e.g. barrel_topic(3, 'command') -> '/barrel_3/command'."""
    return f"{barrel_ns(barrel_id)}/{leaf}"


def barrel_frame(barrel_id: int) -> str:
    return f"barrel_{int(barrel_id)}/base_link"


def barrel_odom_frame(barrel_id: int) -> str:
    return f"barrel_{int(barrel_id)}/odom"


def sim_ground_truth_topic(barrel_id: int) -> str:
    return f"/sim{barrel_ns(barrel_id)}/ground_truth"


@dataclass(frozen=True)
class TopicSpec:
    name: str
    type: str           # ROS 2 type name, e.g. 'rsb_msgs/msg/BarrelCommand'
    publisher: str
    subscribers: str
    rate: str           # documented rate
    qos: str            # key of QOS
    nominal_hz: float | None = None   # expected message rate at default parameters (None: event driven)


def topic_table(barrel_ids, simulated_radio: bool = True, barrel_processes: int | None = None,
                moving_lead: bool = False) -> list[TopicSpec]:
    """Every topic of a run with these barrels, in a stable order (simulated_radio: the lead's
    commands pass through sim_node's radio model, as in every scripts/rsb run; barrel_processes: how many
    processes hold the barrels, one per barrel unless given, each publishing /diagnostics at 1 Hz; moving_lead: the
    scenario has a `lead:` block, the lead drives the shoulder)."""
    barrel_ids = list(barrel_ids)
    diag_sources = 2 + (len(barrel_ids) if barrel_processes is None else barrel_processes)
    table = [
        TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", "sim_node", "all nodes (use_sim_time)",
                  "100 Hz sim time (clock_period 0.01 s)", "reliable", 100.0),
        TopicSpec(SCAN, "sensor_msgs/msg/LaserScan", "sim_node", "lead_node",
                  "LMS200: 75 Hz at 1 deg, 37.5 Hz at 0.5 deg (default), 18.75 Hz at 0.25 deg", "sensor", 37.5),
        TopicSpec(GROUND_TRUTH, "geometry_msgs/msg/PoseArray", "sim_node", "analysis, recorder",
                  "20 Hz sim time, one pose per barrel in ascending id order (NaN: aboard the lead, not on the road)",
                  "reliable", 20.0),
        TopicSpec(MARKERS, "visualization_msgs/msg/MarkerArray", "sim_node", "RViz / Foxglove",
                  "5 Hz sim time", "reliable", 5.0),
        TopicSpec(SIM_EVENTS, "rsb_msgs/msg/SimEvent", "sim_node", "analysis, tests",
                  "on change: contact, work area left/entered, faults", "events", None),
        TopicSpec(HEARTBEAT, "rsb_msgs/msg/Heartbeat", "lead_node", "every barrel_node",
                  "50 Hz (heartbeat_rate)", "heartbeat", 50.0),
        TopicSpec(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray",
                  "lead_node, sim_node, each barrel_node or barrel_fleet", "operator",
                  "1 Hz from each publisher (barrels: command latency)", "reliable", float(diag_sources)),
        TopicSpec(LEAD_PLAN, "rsb_msgs/msg/Plan", "lead_node", "analysis, operator",
                  "on every new plan: per barrel a nav_msgs/Path stamped t0 + planned time, targets, makespan, "
                  "lower bound, validation", "latched", None),
        TopicSpec(LEAD_STATE, "rsb_msgs/msg/LeadState", "lead_node", "scripts/rsb run, operator, analysis",
                  "on every phase change and at diagnostics_rate (1 Hz): phase, reason, run-enable, "
                  "per-barrel progress", "latched", None),
        TopicSpec(LEAD_FIXES, "geometry_msgs/msg/PoseArray", "lead_node", "analysis",
                  "every scan: the laser fixes, one pose per barrel in ascending id order (NaN: not seen)",
                  "reliable", 37.5),
        TopicSpec(LEAD_MARKERS, "visualization_msgs/msg/MarkerArray", "lead_node", "RViz / Foxglove",
                  "1 Hz: planned paths, targets, fixes, the limiting barrel", "reliable", 1.0),
        TopicSpec(LEAD_SCENE, "visualization_msgs/msg/MarkerArray", "lead_node", "RViz / Foxglove",
                  "once at start: the work area, the road's edge and lane lines, the curb, the laser and its field "
                  "of view", "latched", None),
    ]
    if moving_lead:
        table += [
            TopicSpec(LEAD_GOAL_POSE, "geometry_msgs/msg/PoseStamped", "lead_node", "sim_node (the lead's base)",
                      "1 Hz while the lead drives to a station: its x on the shoulder line, map frame", "reliable", None),
            TopicSpec(LEAD_POSE, "geometry_msgs/msg/PoseWithCovarianceStamped", "sim_node (the lead's GNSS and "
                      "odometry)", "lead_node", "10 Hz (lead_pose_rate): the lead's own pose estimate, map frame",
                      "reliable", 10.0),
            TopicSpec(LEAD_TWIST, "geometry_msgs/msg/TwistWithCovarianceStamped", "sim_node (the lead's wheels and "
                      "gyro)", "lead_node", "with each /lead/pose, the same stamp: the base's forward speed and yaw "
                      "rate, frame lead/base_link", "reliable", 10.0),
            TopicSpec(SIM_LEAD_TRUTH, "nav_msgs/msg/Odometry", "sim_node", "analysis, recorder",
                      "20 Hz sim time: the lead vehicle's true pose and speed", "reliable", 20.0),
            TopicSpec(LEAD_LOCALIZED, "geometry_msgs/msg/PoseWithCovarianceStamped", "lead_node", "analysis",
                      "once per station: the lead's pose as it localized itself there (pose source and placed "
                      "barrels), map frame", "latched", None),
        ]
    for i in sorted(int(b) for b in barrel_ids):
        if simulated_radio:
            table.append(TopicSpec(RADIO_PREFIX + barrel_topic(i, "command"), "rsb_msgs/msg/BarrelCommand",
                                   "lead_node", "sim_node (radio model)",
                                   "simulation only: what the lead transmits to the barrel", "reliable", None))
        table += [
            TopicSpec(barrel_topic(i, "command"), "rsb_msgs/msg/BarrelCommand",
                      "sim_node (radio model)" if simulated_radio else "lead_node", f"barrel_{i}",
                      "one per period (5 s, 0.2 Hz) while deploying, plus identification and corrections, "
                      "2 copies, resent every 0.25 s until acknowledged; the barrel reads it best effort (radio_command)",
                      "reliable", None),
            TopicSpec(barrel_topic(i, "status"), "rsb_msgs/msg/BarrelStatus", f"barrel_{i}", "lead_node",
                      "4 Hz (status_rate) and on every accepted or rejected command; the lead reads it best effort "
                      "(radio_stream)", "reliable", 4.0),
            TopicSpec(barrel_topic(i, "odom"), "nav_msgs/msg/Odometry", f"barrel_{i}", "lead_node",
                      "10 Hz dead-reckoned pose in the barrel's odom frame (REP-105: continuous, never reset; "
                      "the map-frame pose is in BarrelStatus) and its twist; the lead reads it best effort (radio_stream)", "reliable", 10.0),
            TopicSpec(barrel_topic(i, "wheel_cmd"), "rsb_msgs/msg/WheelCommand", f"barrel_{i}", "sim_node",
                      "20 Hz (control cycle 0.05 s)", "reliable", 20.0),
            TopicSpec(barrel_topic(i, "wheel_state"), "rsb_msgs/msg/WheelState", "sim_node", f"barrel_{i}",
                      "50 Hz sim time", "reliable", 50.0),
            TopicSpec(sim_ground_truth_topic(i), "nav_msgs/msg/Odometry", "sim_node", "analysis, recorder",
                      "20 Hz sim time, true pose and twist", "reliable", 20.0),
        ]
    return table


def markdown_table(barrel_ids=(1,), moving_lead_only: bool = False) -> str:
    """The README topic table (per-barrel rows shown for barrel 1 with the id as N); moving_lead_only: the rows a
    scenario with a lead block adds."""
    rows = ["| Topic | Type | Publisher | Subscribers | Rate | QoS |", "|---|---|---|---|---|---|"]
    table = topic_table(barrel_ids, moving_lead=moving_lead_only)
    if moving_lead_only:
        table = [t for t in table if t.name not in {u.name for u in topic_table(barrel_ids)}]
    for t in table:
        q = QOS[t.qos]
        qos = f"{q['reliability']}, {q['durability']}, {q['history']} {q['depth']}"
        name = t.name.replace("barrel_1", "barrel_N")
        rows.append(f"| `{name}` | `{t.type}` | {t.publisher.replace('barrel_1', 'barrel_N')} | "
                    f"{t.subscribers.replace('barrel_1', 'barrel_N')} | {t.rate} | {qos} |")
    return "\n".join(rows)
