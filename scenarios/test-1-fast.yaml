description: test-1 at 0.09 m/s with a shorter crawl schedule (t_s 0.6 s, t_c 0.3 s; Table III has 1.0 / 0.5) and the front reach
# The fastest speed of the sweep at this schedule at which reactive stays below nominal in ZMP violations, share and
# largest 20 ms-kept distance (40 s: 0.8 vs 5.4 %, 1.2 vs 3.0 cm; the largest single sample 17.2 vs 11.0 cm). It
# needs com_planner.front_reach_ahead_m: reactive's bent front feet land late where their footholds are beyond the
# reach of the pelvis the payload puts back, and without it reactive tips more than nominal from 0.075 m/s on
# (0.083 m/s 0.8 vs 0.1 %, 0.09 m/s 1.1 vs 0.4 % in 30 s); with it nominal's pelvis comes forward too and, its payload
# not compensated, it tips more (0.083 m/s 0.1 -> 3.2 %). At 0.1 m/s with it reactive 2.1 vs 8.9 %, but its kept
# distance 14.5 vs 3.1 cm; no fall in either mode (README, issue 14 item 4).
duration_s: 40.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0}, {t: 4.0, vx: 0.09}, {t: 36.0}]
planner: {t_swing_s: 0.6, t_contact_s: 0.3, max_step_length_m: 0.324, front_reach_ahead_m: 0.5}
