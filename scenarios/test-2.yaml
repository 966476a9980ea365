description: paper test-2, 2 x 10 kg, arm poses pose-1 -> pose-2 -> pose-3 -> pose-4 changed while walking
duration_s: 80.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}, {t: 20.0, pose: pose-2}, {t: 38.0, pose: pose-3}, {t: 56.0, pose: pose-4}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: 0.05}, {t: 76.0, vx: 0.0}]
