# barrel_node parameters (SI units); the same for every barrel, barrel_id comes from the
# command line (-p barrel_id:=N). "/**" matches the node whatever its name (barrel_<id>).
/**:
  ros__parameters:
    barrel_id: 0                  # 1..65535, required
    control_period: 0.05          # s, PID cycle (thesis 4.3.4: 0.05 s)
    kp: 20.0                      # PID gains on wheel angle (thesis 4.4.2: Kp 20, Ki 0.8, Kd 5)
    ki: 0.8
    kd: 5.0
    pid_form: per_cycle           # per_cycle: Kd x (e - e_prev), Ki x sum(e) (stable at 0.05 s); per_second:
                                  # eq. 4-17 literally, Kd de/dt (unstable at 0.05 s on the identified plant)
    scheme: tracking              # original (Fig. 4-7) | revised (Fig. 4-8, the thesis's) | tracking (Kanayama, ours)
    hold_deadband: 0.05           # rad, tracking scheme at rest: no drive within this wheel-angle error
    tracking:                     # Kanayama gains of the tracking scheme
      k_x: 2.0                    # 1/s, along-track error
      k_y: 40.0                   # 1/m^2, cross-track error
      k_psi: 6.0                  # 1/m, heading error
    heartbeat_timeout: 0.5        # s without a valid heartbeat -> motors off, latched
    wheel_state_timeout: 0.5      # s without an encoder reading -> motors off, fault flag
    status_rate: 4.0              # Hz, periodic BarrelStatus (also sent on every command); with the lead's
                                  # link_timeout it sets the false link-loss rate (rsbtools.heartbeat_budget)
    odom_rate: 10.0               # Hz, dead-reckoned nav_msgs/Odometry
    diagnostics_rate: 1.0         # Hz, /diagnostics: this process's command latency (median, p99, max in ms)
    wheel_radius: 0.10            # m, the controller's model of the wheels
    track_width: 0.40             # m
    max_segment_duration: 60.0    # s, longest MOVE/TURN_IN_PLACE segment accepted
    max_segment_distance: 3.0     # m, farthest waypoint accepted from the measured pose
    discrepancy_threshold: 0.5    # m, odometry vs. lead's measured pose before a local fault
    catch_up_limit: 1.0           # s, a MOVE/TURN runs from its command's stamp (the lead's clock, shared: sim time
                                  # here) when it arrives at most this late, so radio delay is caught up; 0: from
                                  # arrival. Real barrels need their clocks synced to the lead's (docs/reliability.md)
    key_file: ""                  # the work zone's radio key (hex, mode 0600; docs/security.md). Empty or
                                  # unreadable: the barrel accepts no command and never arms
