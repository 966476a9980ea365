description: paper test-3, walk up a 15 cm step with 2 x 10 kg in the hands
duration_s: 70.0
payload_kg: {left: 10.0, right: 10.0}
terrain: {step_enabled: true, step_x_m: 0.9, step_height_m: 0.15}
arm_poses: [{t: 0.0, pose: pose-1}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: 0.05}, {t: 66.0, vx: 0.0}]
