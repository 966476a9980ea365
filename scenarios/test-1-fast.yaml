description: test-1 at 0.067 m/s with a shorter crawl schedule (t_s 0.6 s, t_c 0.3 s; Table III has 1.0 / 0.5)
# The fastest speed of the sweep at this schedule at which reactive stays below nominal in ZMP violations (40 s: no
# sample outside vs one). Faster, reactive's bent front feet land late (their footholds out of reach of the pelvis
# the payload puts back) and it tips more than nominal: 0.075 m/s 0.3 vs 0.0 % and 0.083 m/s (step cap 0.30 m)
# 0.9 vs 0.2 % (30 s each), 0.1 m/s 3.3 vs 1.5 % (40 s); no fall in either mode (README, issue 14 item 4).
duration_s: 40.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0}, {t: 4.0, vx: 0.0667}, {t: 36.0}]
planner: {t_swing_s: 0.6, t_contact_s: 0.3, max_step_length_m: 0.24}
