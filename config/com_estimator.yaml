# com_estimator defaults (paper Sec. III-B, Table I). The one source of the estimator's default values:
# the node declares these, and the ROS-free core reads them through estimator.config.default_config().
com_estimator:
  ros__parameters:
    # Noise preset: param-1 (Table I), param-2 (Q c_e entries 1e-6), param-3 (R acceleration entries 1e-4),
    # or custom (= use q_diag / r_diag below). A named preset overrides q_diag / r_diag.
    preset: param-1
    # Process noise diagonal for the state [c_x, c_y, c'_x, c'_y, c_e_x, c_e_y] (used when preset = custom).
    q_diag: [1.0e-8, 1.0e-8, 1.0e-4, 1.0e-4, 1.0e-8, 1.0e-8]
    # Measurement noise diagonal for [c_x, c_y, c''_x, c''_y] (used when preset = custom).
    r_diag: [1.0e-6, 1.0e-6, 1.0e-2, 1.0e-2]
    com_height_m: 0.735           # LIPM height h, omega = sqrt(g / h) [m] (nominal standing CoM height)
    contact_force_on_n: 120.0     # a foot enters stance when its estimated normal force exceeds this [N]
    contact_force_off_n: 60.0     # ... and leaves stance when it drops below this [N] (hysteresis)
    # Weight of eq. (9)'s six unactuated (base) rows. They hold the nominal model's total weight, which an unknown
    # payload invalidates; 0 = estimate forces from the leg joint torques only, 1 = eq. (9) as printed.
    contact_base_row_weight: 0.0
    max_imu_age_s: 0.02           # an IMU sample older (or newer) than this w.r.t. the joint state is stale [s]
    initial_offset_std_m: 0.15    # prior standard deviation of c_e after start / reset [m]
    # true: the prior mean of c_e after start / reset is the force balance's CoP minus the nominal CoM (a restarted
    # estimator under 20 kg starts near the true offset); false: 0, as the paper starts
    initial_offset_from_forces: true
    imu_missed_periods: 10.0      # 10 ms periods (sim time) without an IMU sample -> degraded mode no_imu
    # Online payload identification (estimator/payload_identification.py). Its output is published and recorded
    # only: nothing consumes it (the planner and controller never see it).
    payload_window_s: 3.0              # mean of the force-sum mass over this window: two crawl strides [s]
    payload_change_window_s: 1.5       # newest span compared with the window before it to detect a change [s]
    payload_change_threshold_kg: 4.0   # a jump larger than this restarts the window (walking noise of 1.5 s means: ~1.2 kg std)
    payload_mass_tolerance_kg: 2.0     # the window's standard error at which the mass confidence reaches 0 [kg]
    payload_offset_std_m: 0.013        # standard deviation of the filter's c_e (median CoM-offset error, test-1) [m]
    payload_location_tolerance_m: 0.2  # location standard deviation at which its confidence reaches 0 [m]
    payload_min_mass_kg: 1.0           # lighter: "no payload", not located [kg]
