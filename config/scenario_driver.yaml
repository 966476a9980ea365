# scenario_driver: plays a scenario (scenarios/<name>.yaml) and judges the run from ground truth.
scenario_driver:
  ros__parameters:
    scenario: test-1        # name in scenarios/ or a path to a scenario YAML
    mode: reactive          # the planner mode this run should have (reactive | nominal); checked, see scenario_applied
    results_dir: ""         # write <results_dir>/metrics.json at the end ("" = do not write)
    exit_when_done: true    # shut the driver down after the scenario's duration (the launcher then stops the graph)
    cmd_vel_rate: 10.0      # [Hz, sim time] /cmd_vel publication rate
    judge_bag_path: ""      # judge from this bag (the run's bag_recorder's) instead of live subscriptions; "" = live
