description: walk forward while the payload changes, 2 x 10 kg -> none (28 s) -> 2 x 10 kg (52 s)
duration_s: 76.0
payload_kg: {left: 10.0, right: 10.0}
payload_changes: [{t: 28.0, left: 0.0, right: 0.0}, {t: 52.0, left: 10.0, right: 10.0}]
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0}, {t: 4.0, vx: 0.05}, {t: 72.0}]
