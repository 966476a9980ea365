# sim_bridge: MuJoCo emulation of CENTAURO. Load with: --ros-args --params-file config/sim_bridge.yaml
sim_bridge:
  ros__parameters:
    payload_mass_left: 0.0      # [kg] payload in the left hand (0 = none); changeable while running
    payload_mass_right: 0.0     # [kg] payload in the right hand
    lockstep: true              # true: tick k+1 waits for the outputs due at tick k (sim_bridge/lockstep.py)
    # ... the command every tick, the estimate and the planner reference at 10 ms boundaries (read at start)
    lockstep_outputs: [joint_command, est_com_offset, planner_reference]
    command_timeout: 0.5        # [s, wall clock] lockstep: an output this late is absent until it publishes again
    startup_timeout: 30.0       # [s, wall clock] lockstep: tick 0 waits this long for every awaited output
    startup_readers: ""         # lockstep: nodes tick 0 also waits for, until each reads every judged topic
    control_period: 0.005       # [s] one control tick (200 Hz)
    physics_timestep: 0.001     # [s] MuJoCo timestep (1 kHz)
    # [s] time constant of the feet's friction rows (their normal rows keep MuJoCo's 0.02 s); MuJoCo uses at least two
    # timesteps. MuJoCo's friction holds no position, so a loaded foot creeps at (the tangential acceleration its
    # solver does not see) / (2 / (0.95 x this)): 0.02 (MuJoCo's, the default) ~1.3 mm/s inside the cone (test-4
    # nominal 15-22 cm over the walk), 0.002 ~0.1 mm/s but the elliptic cone chatters where feet slide at its edge
    # and backward reactive fell (README, "How the robot tracks its commands"). Applied at the next ~/reset.
    foot_friction_timeconst: 0.02
    torque_noise_std: 0.0       # [N m] Gaussian noise on the measured joint torques
    seed: 0                     # noise seed
    # [Hz, sim time] the true CoM, CoM offset, payload mass and location, pelvis odometry and contact forces (9 of the
    # 13 evaluation-only /sim/ground_truth topics), on every (200 / this)-th tick; 0 = off. Only the judging reads
    # them, against the 100 Hz estimates: 100 judges the same run as 200 did (bench/bench_ground_truth_rate.py).
    # The ZMP, CoP, support polygon and non-foot contact count stay at 200 Hz: the judging reads single ticks there.
    ground_truth_rate_hz: 100.0
    tf_rate_hz: 50.0            # [Hz, sim time] /tf for RViz / Foxglove (0 = off); read at start-up
    ground_truth_markers_rate_hz: 10.0  # [Hz, sim time] /sim/ground_truth/markers (0 = off); read at start-up
    # Joint impedance (kp_<group>, kd_<group>): config/shared.yaml; a change applies at once
    # The gains applied are written here at start and at every change (keyed /**), for a controller that restarts
    # mid-walk: the launchers set it and pass the file to the controller ('' = nowhere; read-only)
    servo_gains_file: ""
