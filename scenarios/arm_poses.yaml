# Arm poses (paper test-2, Fig. 9), joint angles [rad] in order j_arm1_1..6, j_arm2_1..6 (right = mirror of left).
# Derived once by position IK of the hand centres (ball1/ball2) on the nominal model at the standing pose; the
# resulting true-CoM offset with 2 x 10 kg is noted per pose (pinocchio, point masses at the hands).
pose-1:  # carrying pose, hands at (0.75, +-0.25, 0.75) m: offset x ~ 8.7 cm (test-1)
  [-0.309, 0.427, 0.159, -0.613, 0.039, -0.016, -0.309, -0.427, -0.159, -0.613, -0.039, -0.016]
pose-2:  # close to the trunk, hands at (0.45, +-0.22, 0.80) m: offset x ~ 4.9 cm
  [0.72, 0.199, 0.043, -1.737, -0.011, -0.64, 0.72, -0.199, -0.043, -1.737, 0.011, -0.64]
pose-3:  # low and wide, hands at (0.60, +-0.30, 0.68) m: offset x ~ 6.8 cm
  [0.175, 0.338, 0.182, -0.94, 0.038, -0.22, 0.175, -0.338, -0.182, -0.94, -0.038, -0.22]
pose-4:  # high, hands at (0.72, +-0.18, 0.95) m: offset x ~ 8.4 cm
  [-0.061, 0.435, 0.17, -1.469, 0.035, -0.356, -0.061, -0.435, -0.17, -1.469, -0.035, -0.356]
