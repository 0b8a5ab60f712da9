# sim_node parameters (SI units). scripts/rsb run passes scenario, barrel_count, autostart and
# real_time_factor on the command line; everything else comes from here.
sim_node:
  ros__parameters:
    scenario: ""                  # path of the scenario YAML (required)
    barrel_count: 0               # simulate the first N barrels of the scenario; 0 = all
    real_time_factor: 1.0         # sim seconds per wall second (> 0); 0 = lock-step, as fast as the barrels answer
    autostart: true               # false: sim time stays at 0 until /sim/start is called
    physics_rate: 1000.0          # Hz, fixed integration step of the plant (>= 1000)
    clock_period: 0.01            # s, sim-time period of /clock
    scan_rate: 0.0                # Hz of /scan; 0 = the LMS200 rate of the resolution (75/37.5/18.75 Hz)
    wheel_state_rate: 50.0        # Hz, encoder readings per barrel
    ground_truth_rate: 20.0       # Hz, /sim/ground_truth and /sim/barrel_N/ground_truth
    marker_rate: 5.0              # Hz, /sim/markers
    diagnostics_rate: 1.0         # Hz, /diagnostics (achieved real-time factor, clipped commands, faults)
    lead_pose_rate: 10.0          # Hz, /lead/pose: the lead vehicle's own localization (a scenario with a lead block)
    loader_duration: 5.0          # s of sim time the lead's loader takes to load or set down a barrel (/lead/loader)
    loader_reach: 3.0             # m from the lead vehicle's centre to the barrel it loads or the spot it sets one down
    lockstep: true                # advance sim time period by period, each once every barrel has sent its wheel
                                  # command (real barrels have a CPU each; a starved process must not miss periods)
    lockstep_period: 0.05         # s, lock-step mode: sim time per step (the barrels' control period)
    lockstep_timeout: 2.0         # s wall, lock-step mode: go on without an answer after this (counted)
    radio_relay: false            # true: deliver /radio/barrel_N/command to /barrel_N/command (radio model, faults)
    laser_noise_std: 0.005        # m, 1-sigma range noise before quantization
    laser_quantization: 0.01      # m, LMS200 cm mode
    # Barrel plant (thesis 4.4.1), wheel side of the drive chain. yaw_inertia, viscous and
    # torque_constant are identified from the thesis root locus: scripts/rsb experiment rootlocus.
    plant:
      mass: 11.0                  # kg (thesis 2.3.1: under 12 kg)
      wheel_radius: 0.1           # m (thesis 2.3.2: 20 cm wheels)
      track_width: 0.4            # m, D (not in the thesis; 0.5 m base)
      yaw_inertia: 0.3934         # kg m^2, J (identified)
      viscous: 2.304              # N m s/rad, c (identified)
      torque_constant: 1.215      # N m/A = V s/rad, beta (identified)
      coulomb: 4.496              # N m, Coulomb friction tau_c (calibrated, see below)
      vcc: 12.0                   # V, battery
      winding_resistance: 0.5     # ohm, R of eq. 4-18 (sets the back-EMF current limit)
      v_ref_dac: 5.0              # V, LM18245 DAC reference
      r_sense: 1105.0             # ohm, LM18245 sense resistor: C_H = (v_ref/16)(4000/r_sense) A per step
      backlash_left: 0.0113       # rad, drive-chain play of the left wheel (calibrated)
      backlash_right: 0.0513      # rad, of the right wheel (calibrated)
      counts_per_revolution: 2000 # encoder counts per wheel revolution
    # Odometry error sources (issue 3), calibrated (with coulomb and the backlashes above) against the
    # thesis's 100 repeated moves (6.2.2): scripts/rsb experiment odometry with the friction up to 6 N m,
    # then set by hand from a grid around that fit (README: the simulator's calibration). Over seeds
    # 3/7/11/19/23 the revised scheme with the cubic law gives on-board mean 4.25-5.17 cm (thesis 4.2),
    # Gamma shape 4.1-6.0 (6.1); external mean 10.1-11.1 cm (10.2), shape 3.4-5.2 (5.3); rho 0.83-0.87
    # (0.88); major axis 39-48 deg (54). Zeros: ideal robot.
    odometry:
      radius_scale: -0.0055       # relative error of the true mean rolling radius (tyre deflection under load)
      radius_scale_std: 0.0       # relative, 1 sigma, per barrel: spread of the rolling radius
      radius_mismatch: 0.0        # relative difference of the true wheel radii (L - R) / r
      track_error: 0.0121         # relative error of the true track width (contact patches)
      slip_per_metre: 0.00066     # m per sqrt(m) of travel, random ground slip per wheel
      coulomb_std: 0.0466         # relative, 1 sigma, per wheel: spread of the Coulomb friction
      creep: -0.05                # relative: centre travel = (1 + creep) x the wheels' mean ground travel
      creep_std: 0.06             # relative, 1 sigma, per barrel: spread of the creep
      vcc_std: 0.0052             # V, 1 sigma, per barrel: battery voltage (state of charge)
      coulomb_common_std: 0.1     # relative, 1 sigma, per barrel: friction spread common to both wheels (surface, temperature)
