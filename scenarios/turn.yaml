description: 2 x 10 kg in the hands, arms in the carrying pose, turn on the spot to the left (about 100 deg)
duration_s: 38.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0}, {t: 4.0, wz: 0.06}, {t: 34.0}]
