description: payload identification, 2 x 10 kg carried, the right hand's 10 kg dropped while walking (at 20 s)
duration_s: 40.0
payload_kg: {left: 10.0, right: 10.0}
payload_changes: [{t: 20.0, left: 10.0, right: 0.0}]
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: 0.05}, {t: 36.0, vx: 0.0}]
