description: 2 x 10 kg in the hands, arms in the carrying pose, walk to the left
duration_s: 76.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0}, {t: 4.0, vy: 0.05}, {t: 72.0}]
