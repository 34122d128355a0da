# The sensitivity study, part 1: every open value of the configuration (cr_sim.config), one at
# a time around our reading of the paper, 3-5 values across its plausible range; 50
# experiments x 300 trials per cell and condition, like the paper's Fig. 3.
#   python -m cr_study.sweep studies/sensitivity/one_at_a_time.yaml --out runs/sensitivity
runs: 50
trials: 300
seed: 0
base: {profile: simulation}
factors:
  world.arena_size: [1.5, 2.0, 3.5, 5.0]
  world.wheel_base: [0.08, 0.16, 0.24]
  world.body_radius: [0.07, 0.15, 0.2]
  camera.field_of_view: [1.5708, 2.0944, 4.1888]          # pi/2, 2 pi/3, 4 pi/3
  camera.face_visible_half_angle: [0.5236, 0.7854, 1.5708, 2.0944]   # pi/6 .. 2 pi/3
  camera.led_visible_half_angle: [1.5708, 2.0944]          # the LED seen from the front only
  camera.bearing_noise: [0.02, 0.05, 0.1]
  camera.scale_noise: [0.1, 0.2, 0.4]
  camera.loss_probability: [0.01, 0.03, 0.1]
  calibration.reference_distance: [0.6, 0.75, 1.2]
  ir.half_angle: [0.1745, 0.2618, 0.5236]                  # pi/18, pi/12, pi/6
  ir.range: [0.6, 1.2, 1.5]
  ir.forward_offset: [0.0, 0.05, 0.15]
  ir.right_offset: [0.0, 0.05]
  ir.success_probability: [0.3, 0.5, 0.7]
  placement.mode: [random_moves, none]
  control.delay: [0.2, 0.24, 0.4]
  control.receiver_phase: [0.05, 0.1]
  learner.alpha: [0.05, 0.25, 0.5]
  learner.gamma: [0.9, 0.99]
  learner.lam: [0.0, 0.8, 0.95]
  learner.c_beta: [0.01, 0.2, 1.0]
  learner.beta_max: [10.0, 1000.0]
  learner.k_beta: [3, 10]
  learner.beta_grid: [shared]
  learner.rbf_sigma: [0.15, 0.4]
  learner.option_timeout: [3, 10]
  learner.loss_reward: [-0.5, -2.0, -5.0]
  learner.loss_reward_mode: [per_search_step]
  learner.loss_terminal: [false]
  learner.trace_reset_on_loss: [false]
  learner.search: [toward_last_seen]
  partner.policy: [random]
combinations:
  - {placement.mode: random_moves, placement.moves: 3}
  - {placement.mode: random_moves, placement.moves: 30}
  - {partner.policy: frozen, partner.freeze_after: 50}
  - {partner.policy: frozen, partner.freeze_after: 150}
  - {learner.loss_reward_mode: per_search_step, learner.loss_terminal: false}
  - {learner.loss_terminal: false, learner.trace_reset_on_loss: false}
  - {profile: hardware}
