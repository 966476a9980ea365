description: test-1's payload and arm pose (2 x 10 kg, pose-1), walk backwards at 0.05 m/s
duration_s: 76.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: -0.05}, {t: 72.0, vx: 0.0}]
