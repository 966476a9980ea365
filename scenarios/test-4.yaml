description: paper test-4, test-1 with gamma = 0 (the planner only maximises the stability margin)
duration_s: 76.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: 0.05}, {t: 72.0, vx: 0.0}]
planner: {gamma: 0.0}
