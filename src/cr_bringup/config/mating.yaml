# The plumbing of the mating-task graph: one file for both robots (/** wildcards) with
# per-robot sections. The world, the cameras, the IR channel and the learners are the run's
# configuration (cr_sim.config: python -m cr_sim.config prints it), which the experiment
# launcher and the launch file give each node on top of this file, with what varies per run
# (seed, experiment, trials, mode, use_macros, checkpoints).
/**/learner:
  ros__parameters:
    checkpoint_every: 500      # control steps

/**/wheels:
  ros__parameters:
    watchdog_timeout: 1.0      # s of the graph's clock

/**/ir_link:
  ros__parameters:
    timeout: 0.1               # s of the node's clock (sim time in lockstep)
    # auth_key (the IR frames' key, hex) is not set here: the launcher and the launch file
    # give both links a new one per run; without it (a link started by hand) the default ''
    # means no authentication

/cr1/learner:
  ros__parameters:
    role: sender
/cr2/learner:
  ros__parameters:
    role: receiver

/cr1/ir_link:
  ros__parameters:
    robot_id: 1
    partner_id: 2
    role: sender
/cr2/ir_link:
  ros__parameters:
    robot_id: 2
    partner_id: 1
    role: receiver

/simulator:
  ros__parameters:
    mode: lockstep
    trials: 0                  # 0 = until shut down
    robots: ['/cr1', '/cr2']
    retransmit_after: 0.5      # s of wall time before an unanswered step is sent again
