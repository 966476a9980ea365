description: 2 x 10 kg in the hands, walk forward and to the left (within the lateral step cap) while turning left
duration_s: 46.0
payload_kg: {left: 10.0, right: 10.0}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0}, {t: 4.0, vx: 0.03, vy: 0.016, wz: 0.02}, {t: 42.0}]
