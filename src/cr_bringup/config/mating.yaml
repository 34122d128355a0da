# Parameters of the mating-task graph: one file for both robots (/** wildcards) with
# per-robot sections. What varies per run (seed, trials, mode, use_macros, checkpoints) is
# given on top of this by the experiment launcher or the launch file.
/**:
  ros__parameters:
    seed: 0

/**/vision:
  ros__parameters:
    a0: 261.0                  # px; = cr_sim.camera.SIMULATION_A0 (calibrated: s = 0.6 at 0.9 m)
    fov: 3.141592653589793     # rad, [-pi/2, pi/2]

/**/learner:
  ros__parameters:
    use_macros: true
    alpha: 0.125               # Table II
    gamma: 0.95
    lam: 0.4
    c_beta: 0.05
    beta_max: 100.0
    k_beta: 5
    rbf_sigma: 0.25
    option_timeout: 5
    checkpoint_every: 500      # control steps
    compute_delay: 0.0         # s; Table II's robot: 0.24

/**/wheels:
  ros__parameters:
    max_wheel_speed: 0.25      # m/s (Table I's fastest wheel: 0.2)
    watchdog_timeout: 1.0      # s of wall time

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
    max_steps_per_trial: 5000
    ir_profile: simulation     # realtime runs use: hardware
    placement: uniform
    image_noise: 0.0
    vision_loss: 0.0
    retransmit_after: 0.5
    robot_timeout: 5.0
