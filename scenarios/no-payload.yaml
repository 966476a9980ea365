description: baseline, flat ground, no payload, arms in pose-1, walk forward
duration_s: 48.0
payload_kg: {left: 0.0, right: 0.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: 0.07}, {t: 44.0, vx: 0.0}]
