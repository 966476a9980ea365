description: 2 x 10 kg in the hands, arms in the carrying pose, walk to the left just below the lateral step cap (0.016 m/s)
duration_s: 76.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
# max_lateral_step_m 0.10 m per 6 s crawl cycle = 0.0167 m/s: the fastest sideways walk the planner does at Table III
# timing (a faster command is scaled down to it; at 0.05 m/s the legs' lateral reach is exceeded, see com_planner.yaml)
cmd_vel: [{t: 0.0}, {t: 4.0, vy: 0.016}, {t: 72.0}]
