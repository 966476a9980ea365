# Payload capacity of test-1 (flat ground, arms in pose-1, 0.05 m/s): payload per hand x gamma x mode, 30 s each
# (26 s = four crawl cycles of walking). 30 cases, sized for a shared 2-core machine; see README "Campaigns".
name: capacity-map
scenario: test-1
duration_s: 30.0
sample: grid
parameters:
  payload_per_hand_kg: [10, 15, 20, 25, 30]
  gamma: [0.0, 0.5, 1.0]
  mode: [reactive, nominal]
