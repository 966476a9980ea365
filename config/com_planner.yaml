# com_planner defaults (paper Sec. III-A, Table III). The one source of the planner's default values:
# the node declares these, and the ROS-free core reads them through planner.config.default_config().
# The terrain_* parameters come from config/shared.yaml.
com_planner:
  ros__parameters:
    alpha: 1.0e-6                 # jerk weight (Table III)
    beta: 1.0                     # ZMP -> stance-feet centre (Table III)
    gamma: 1.0                    # pelvis -> all-feet centre (Table III)
    w_min: 0.10                   # vertex weight bounds (Table III)
    w_max: 0.80
    # Not in the paper: on three feet, the swinging leg's diagonal partner carries at least this weight, i.e. the ZMP
    # stays 0.15 x 0.49 m = 7.4 cm inside the diagonal the robot would tip over (w_min alone: 4.9 cm; measured: the
    # real robot tipped onto that diagonal in 43 % of the front swings' time, test-1 reactive). 0.2 and 0.25 tipped
    # more in the four-feet phases (the CoM's zigzag grows), 0.3 fell.
    w_min_tipping: 0.15
    use_estimated_offset: true    # true = reactive mode, false = nominal mode (c_e = 0)
    # Not in the paper: walking backwards (vx < 0) the crawl order mirrored front/hind, LH RF RH LF (planner/gait.py),
    # and the gait frame ramping up to the command over one crawl cycle after a start or a reversal (no catch-up steps
    # of 0.35-0.43 m in the first cycle, planner/frame_ramp.py; it costs v t / 2 = 0.15 m of distance). Measured
    # (`backward` cut to 40 s, test-1's payload, 2026-12-16/17): the paper's order fell at 22.1 s (reactive) / 9.9 s
    # (nominal); mirrored: no fall (1.88 of 1.80 m, ZMP outside 15.2 %, max 49.5 cm, model gap 18.3 cm) / fell 22.6 s;
    # mirrored + ramp: no fall (1.73 m, 14.2 %, 6.2 cm, 4.8 cm) / fell 39.9 s (docs/tracking_history.md, "Walking backwards").
    # Forward, sideways and turning (vx >= 0) use neither.
    backward_crawl: true
    backward_ramp_s: 6.0
    # Not in the paper: walking backwards, in a four-feet phase eq. (4)'s z_ref (the paper: the four feet's centre,
    # where the diagonals cross) moves along the line from the centre of the three feet of the swing before to that
    # of the swing after (1 = all the way; planner.com_planner._zmp_reference). Walking backwards the real robot
    # stood on a diagonal while the plan's CoM crossed it (docs/tracking_history.md, "Walking backwards: tipping in the
    # crossing"). Measured (backward, 76 s, 2026-12-17), fewer than three loaded feet at 0 / 1: reactive 14.1 / 10.5 %,
    # nominal 27.1 % and a fall at 39.9 s / 6.6 %, no fall. Forward, sideways and turning (vx >= 0) do not use it.
    backward_contact_zmp_blend: 1.0
    # Not in the paper: walking backwards, the front feet's mid-stance point is this much further back (the stance
    # centre with it). Backwards the front foot that lifts next must push the CoM across the diagonal in the
    # four-feet phase before its lift-off, at the end of its stance, where the stride has left it furthest ahead:
    # 0.64 m ahead of the planned pelvis, past the leg's reach (knee at the IK's 0.10 rad), and it unloaded (README,
    # issue 14, "Walking backwards: the front feet out of reach"). Measured (backward, 76 s, 2026-12-17), fewer than
    # three loaded feet at 0 / 0.10: reactive 10.5 / 1.1 %, nominal 6.6 / 9.9 % (30 s reactive: 0.15 gave 1.5 %
    # against 0.10's 1.2 %). Forward, sideways and turning (vx >= 0) do not use it.
    backward_front_foot_shift_m: 0.10
    # Not in the paper: walking forward, late in a front swing the gamma term's pelvis target is moved forward to at
    # most this far behind the swinging foot's foothold at its planned touchdown (and one MPC step after), rising at
    # the frame's speed towards it; 0 = off. A bent front leg lands late when its foothold is farther ahead of the
    # pelvis than it reaches (reactive mode stands the pelvis back with the payload). Off: nominal mode, its payload not
    # compensated, tips more wherever it acts (40 s at 0.09 m/s, t_s 0.6 / t_c 0.3, 0 -> 0.5: reactive ZMP outside
    # 1.1 -> 0.8 %, kept 20 ms 17.6 -> 1.2 cm; nominal 0.4 -> 5.4 %), and at Table III's timing it acts too (test-1,
    # 76 s: reactive 0.0 -> 0.0 % but its model gap 4.9 -> 6.0 cm; nominal 1.1 -> 10.1 %). scenarios/test-1-fast sets 0.5.
    front_reach_ahead_m: 0.0
    horizon_steps: 20             # N (Table III)
    sample_time_s: 0.1            # T [s] (Table III)
    t_swing_s: 1.0                # t_s [s] (Table III)
    t_contact_s: 0.5              # t_c [s] (Table III)
    # Per swing = per crawl cycle (4 strides, 6 s): 0.30 m caps the speed at 0.05 m/s. A front foot then lands
    # 0.125 m ahead of its nominal point; at 0.42 m (0.07 m/s) it landed at the leg's reach with a payload (measured).
    max_step_length_m: 0.30
    # Not in the paper: sideways the legs reach less far. Walking left, a right foot lands 0.125 m inside its nominal
    # point per 0.30 m step (|y| 0.23 m from the pelvis axis), where the hind leg is at the edge of its workspace
    # (its plane passes 0.115 m from the hip-yaw axis: |y| < 0.21 m is out of reach, the hip yaw swings by 1.5 rad
    # near it), and a left front foot lands 0.48 m out, past the front leg's reach with the pelvis 6-10 cm behind
    # (reactive). Measured (sideways, 2026-12-16): at 0.30 m both modes fell at 9.3-9.8 s (hind foot unloaded with
    # its hip yaw at the edge, front knees straight); at 0.15 m (0.025 m/s, 76 s) nominal walked 1.71 of 1.70 m,
    # reactive fell at 33.8 s; at 0.10 m (0.017 m/s) reactive walked the 76 s (docs/tracking_history.md, "Sideways walking").
    max_lateral_step_m: 0.10
    step_height_m: 0.09           # swing apex above the higher of lift-off and touchdown [m]
    com_height_m: 0.735           # nominal standing CoM height [m]
    # Mid-stance contact points in the pelvis frame = robot_model.STANDING_FOOT_XY_M
    nominal_foot_front_x_m: 0.47
    nominal_foot_hind_x_m: -0.217
    nominal_foot_half_width_m: 0.355
    # Node only (lockstep): wall-clock wait of a step for the estimate of the previous step; 0 = no wait [s]
    input_wait_s: 0.2
    # Degraded modes (node only), a few missed periods of sim time, not a wait per step:
    estimate_missed_periods: 10.0     # 10 ms periods without an estimate -> no_estimate (reactive: rest on four feet)
    # 10 ms periods without a command -> no_controller (rest; re-plan when back). 20 (0.2 s) fired on a controller
    # merely starved of CPU (lockstep steps on the wall clock without it after the bridge's command_timeout): on a
    # loaded machine (load 12-17, 2026-12-16) 5 such flaps of 0.02-0.15 s past it in one 22 s run, each ending in a
    # re-plan from the measured stance, and the robot never walked again (docs/faults_history.md)
    controller_missed_periods: 50.0
    # 10 ms periods: a gap this long in the planner's own steps (it was away) or in the controller's commands (the
    # simulator held the last one) means the robot was held while the plan ran on -> re-plan from the measured
    # stance. 10 = the controller's reference_timeout_s, after which it holds (docs/faults_history.md)
    held_replan_periods: 10.0
