description: test-1 at 0.1 m/s with a shorter crawl schedule (t_s 0.6 s, t_c 0.3 s; Table III has 1.0 / 0.5)
duration_s: 40.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0}, {t: 4.0, vx: 0.1}, {t: 36.0}]
planner: {t_swing_s: 0.6, t_contact_s: 0.3, max_step_length_m: 0.36}
