# Parameters every node that needs them shares ('/**' applies to all nodes when passed with --params-file).
# The terrain is known to the simulator and the planner (touchdown heights); the payload is known only to the simulator.
/**:
  ros__parameters:
    terrain_step_enabled: false
    terrain_step_x_m: 1.2       # x of the step's front edge in world [m]
    terrain_step_height_m: 0.15 # paper test-3 [m]
    # [s, wall clock] after the first /joint_states, this long without one is degraded mode no_joint_states in the
    # estimator, planner and controller (sim time stops with the simulator, so this one is wall clock); lockstep
    # holds a tick for command_timeout (0.5 s) per silent output, and a loaded machine adds to it
    sensor_timeout_s: 2.0
    # [ticks] the command computed from tick k's measurements drives the robot from tick k + this on: 1 = the robot's
    # one-tick latency (its bus cycle), and it lets the lockstep simulator step tick k + 1 while the controller computes
    # tick k's command (sim_bridge/lockstep.py); 0 = the step right after its sensors. Read at start by the simulator,
    # the whole-body controller (which reference it tracks: controller/reference.py) and the headless runner.
    # 0 by default: with 1, test-1 reactive walks (30 s headless: true ZMP outside 1.7 % vs nominal 2.9 %) but its
    # largest ZMP distance outside is 31.8 cm vs nominal's 6.7 cm, and 76 s put it on fewer than three loaded feet
    # 1.2 % of the time (0: 0.8 %); lockstep timing gained nothing measurable on a loaded machine (README, Timing).
    command_latency_ticks: 0
    # [1-99, 0 = off] SCHED_FIFO priority of the node's process once it is built (all its threads; the highest of
    # its nodes in a process of several), as a robot runs its control loop (centauro_payload_walk/rt_scheduling.py).
    # Where the OS refuses (no CAP_SYS_NICE, `ulimit -r` below it) one warning and the normal policy. Read at start.
    # `payload_walk up --rt-priority N` / launch `rt_priority:=N` set it per node: simulator and controller N,
    # estimator N - 1, planner N - 2, the scenario driver and recorder 1.
    rt_priority: 0
