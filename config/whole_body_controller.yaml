# whole_body_controller defaults (paper Sec. III-C, Table II). The one source of the controller's default values:
# the node declares these, and the ROS-free core reads them through controller.config.default_config().
whole_body_controller:
  ros__parameters:
    control_period_s: 0.005        # integration step = one control tick (read-only; the simulator ticks at 200 Hz) [s]
    # Task weights (Table II). Level 1: CoM and pelvis orientation; level 2: legs, arms (hands), upper-body posture.
    weight_com: 1.0
    weight_pelvis_orientation: 0.1
    weight_legs: 1.0
    weight_arms: 1.0
    weight_upper_body: 0.1
    # Task gains K of x_dot = v_ref + K (x_ref - x) [1/s]; K * control_period_s must stay below 1.
    gain_com: 20.0
    gain_pelvis_orientation: 20.0
    gain_legs: 20.0
    gain_arms: 10.0
    gain_upper_body: 5.0
    damping: 1.0e-3                # lambda of lambda |dq|^2 in both levels; 1e-4 let a straight swing knee chatter +-v_max at 100 Hz
    velocity_limit_scale: 0.5      # fraction of the URDF joint velocity limits the QP may use
    reference_timeout_s: 0.1       # hold the posture when the planner reference is older than this (sim time) [s]
    arm_velocity_cap_radps: 0.5    # fastest joint rate while the arms move to a new ~/arm_reference pose [rad/s]
    # [1/s] rate at which the model (base and held stance feet, rigidly in x, y, yaw) is moved onto where the base
    # state (IMU + leg odometry of the measured joints) has the stance feet; 0 = open-loop IK
    alignment_gain: 10.0
    # [-] the model's pelvis turns against this share of the measured (gyro) roll and pitch rate beyond what it
    # commanded: damps the body rocking on the compliant legs (test-1 reactive, 30 s: time on fewer than three feet
    # 11.2 % without, 6.1 % with 0.5); 0 = off
    rocking_damping: 0.5
    # [-] the model's CoM moves against this share of the measured horizontal CoM velocity (stance-leg odometry +
    # gyro, nominal model) beyond what it commanded: damps the ~2 Hz sway of the body on the compliant legs that
    # every lift-off excites (test-1 reactive, 20 s, 2026-12-16: fewer than three loaded feet 4.1 % at 0, 2.2 % at
    # 0.3, 1.2 % at 0.5, 1.6 % at 0.7 and at 0.85; at 1.0 it fell at 4.7 s); 0 = off
    sway_damping: 0.5
    # [rad] a front leg's knee is kept at least this bent from its lift-off until the base state has the foot loaded
    # again, and the landed foot is then held where it landed (not pushed on to the planner's foothold: the
    # shortened step is counted, touchdowns_shortened on /diagnostics); 0 = off, the IK's 0.1 rad bound: the front
    # knees then land straight (every front landing of test-1, both modes). Alone at 0.4, test-1 reactive 30 s is on
    # < 3 loaded feet 3.2 % instead of 1.3 % (the bent leg lands 0.12-0.145 s late), hence front_swing_lowering_m.
    # 0.45, not 0.4: at the option's own bound the landed knee reads 0.3995 and counts straight (< 0.4 rad; test-4
    # nominal 19 of 23 at 0.4). With 0.05 m over 1.5 s (below) test-1/2 land every front foot at 0.45 rad, 0.0 % on
    # < 3 loaded feet reactive, model gap 4.4-4.5 cm (README issue 14, "bent front landings as the default")
    front_landing_knee_rad: 0.45
    # [m] the CoM target is lowered this far below the planner's while a front foot is in its planned swing or, with
    # front_landing_knee_rad, down but not loaded again: the front leg is past its reach before its swing, and 2 cm
    # lower its hip reaches a foothold 0.62 m ahead with the knee at 0.42 rad instead of not at all (nominal leg,
    # pelvis 0.792 m high). test-1 reactive 30 s with the knee at 0.4: < 3 loaded feet 0.5 / 0.1 / 0.1 % and ZMP
    # max 21.5 / 20.9 / 3.9 cm at 0.02 / 0.03 / 0.04 m (the body pitched onto the front pair after the first front
    # landings below 0.04); 0 = off (the front knees then land straight). 0.05 over 1.5 s, not 0.04 over 1.0 s: the
    # same in-rate would not have the front feet bent and on time at the first landings (0.04 over 1.5 s: ZMP kept
    # 20 ms max 21.6 cm at 8.7 s, test-1 reactive); the slower rate keeps the model gap of test-1 reactive at 4.5 cm
    # instead of 4.9 (knee 0.45, 76 s)
    front_swing_lowering_m: 0.05
    # [s] the time the lowering takes to come in (from the front lift-off) and to go out (once the foot is loaded).
    # 1.5: at 0.5 s test-2 reactive's offset error reached 5.1 cm (issue 14's bound 5) and the model gap 6.5 cm; at
    # 1.0 s 4.1 and 5.2 cm (knee 0.4, 0.04 m, 76 s); at 1.5 s with 0.05 m 3.6 and 4.5 cm (knee 0.45)
    front_swing_lowering_ramp_s: 1.5
    # [m] a foot the base state has loaded again in its planned swing (after it lifted), while the planner's swing
    # foot comes down within this height of its lift-off point, is held there in the plane from then on (its height
    # still follows the swing to the foothold's; counted, early_landings_held on /diagnostics), not dragged on along
    # the rest of its swing while the real foot sticks (test-1 nominal 5.4 s: the robot tipped over the rf-lh
    # diagonal, lf down 0.125 s early, dragged 2.3 cm). Earlier in the swing, or on a step's riser, a loaded foot is
    # a scuff and swings on. 0 = off, the default: at MuJoCo's friction it does not pay (0.05, 76 s: model gap
    # test-1 reactive 4.9 -> 5.0, test-2 nominal 4.4 -> 5.0, test-4 nominal 9.6 -> 10.0 cm; the nominal rows' first
    # steps tip further, largest ZMP sample 1.7-4.2 -> 16.7 cm). With the short friction time constant
    # (sim_bridge.foot_friction_timeconst) at 0.05 neither marginal row falls: backward reactive at 0.002 (43.5 s
    # without), test-4 reactive at 0.003 (70.0 s without); the whole table with it is not measured yet
    early_landing_height_m: 0.0
    # [1/s] ZMP feedback (controller/zmp_feedback.py): the CoM reference's offset moves at this times the measured
    # CoP's lead over the plan's ZMP (the CoP of the base state's eq. (9) forces; high-passed, so neither the payload
    # offset nor the odometry's drift is compensated) and leaks back at zmp_feedback_highpass_s: at the ~3 Hz sway a
    # damping on the forces. 0 = off. 0.15 (2026-12-18, every scenario in both modes, none fell; 0.1 and 0.2 walk
    # backward and test-4 reactive, 0.3 made backward reactive fall at 16.5 s): test-2 reactive's largest ZMP sample
    # 2.7 -> none outside, the hard nominal rows' 18-46 cm single samples gone (docs/tracking_history.md, "ZMP feedback")
    zmp_feedback_gain: 0.15
    # [s] time constant of the low-pass whose output is taken off that error, and of the offset's leak
    zmp_feedback_highpass_s: 0.5
    # Node only (lockstep): wall-clock wait of a tick for the reference of the planner's previous step; 0 = no wait [s]
    input_wait_s: 0.2
