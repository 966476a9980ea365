description: soak (bench/bench_soak.py), 10 min with 2 x 10 kg walking forward, turning round on the spot and walking back, twice, the arm poses cycled and the payload put down, picked up and half dropped (it turns rather than walks backwards, which falls; see docs/tracking_history.md)
duration_s: 600.0
payload_kg: {left: 10.0, right: 10.0}
payload_changes: [{t: 200.0, left: 0.0, right: 0.0}, {t: 300.0, left: 10.0, right: 10.0}, {t: 450.0, left: 10.0, right: 0.0}]
arm_poses: [{t: 0.0, pose: pose-1}, {t: 100.0, pose: pose-2}, {t: 220.0, pose: pose-3}, {t: 340.0, pose: pose-4}, {t: 460.0, pose: pose-1}]
cmd_vel: [{t: 0.0, vx: 0.0}, {t: 4.0, vx: 0.05}, {t: 140.0, vx: 0.0}, {t: 150.0, wz: 0.06}, {t: 202.4}, {t: 212.0, vx: 0.05}, {t: 348.0, vx: 0.0}, {t: 358.0, wz: 0.06}, {t: 410.4}, {t: 420.0, vx: 0.05}, {t: 590.0, vx: 0.0}]
