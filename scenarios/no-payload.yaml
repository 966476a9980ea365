description: baseline, flat ground, no payload, arms in pose-1, walk forward
duration_s: 76.0
payload_kg: {left: 0.0, right: 0.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: 0.05}, {t: 72.0, vx: 0.0}]
