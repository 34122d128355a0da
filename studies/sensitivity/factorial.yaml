# The sensitivity study, part 2: the strongest factors of part 1 (one_at_a_time.yaml) in a
# full factorial. Part 1 moved C1 (macros - no macros, last 100 trials) most with
#   learner.beta_max        (10 instead of the paper's 100: C1 +0.41),
#   camera.loss_probability (0.03 per frame: C1 +0.32),
#   world.arena_size        (5 m: C1 -0.10, the strongest push the other way),
# so their combinations are the cells where the paper's failure could appear.
#   python -m cr_study.sweep studies/sensitivity/factorial.yaml --out runs/factorial
runs: 50
trials: 300
seed: 0
base: {profile: simulation}
include_base: false
grid:
  learner.beta_max: [10.0, 30.0, 100.0]
  camera.loss_probability: [0.0, 0.01, 0.03]
  world.arena_size: [2.5, 5.0]
