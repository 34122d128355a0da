# One learner's books of one trial, from its own decisions, published by the learner when the
# trial has ended (after its mating, if any); also says which trial it is ready for.

std_msgs/Header header      # sim time of publication
int32 trial                 # the trial these books are of; -1 before the first trial ended
uint32 next_trial           # the trial this learner has begun and is ready for
bool mated                  # the learner learned from a mating (+1) in this trial
float64 reward              # reward over the trial: +1 for the mating, the loss reward (-1) per loss of vision
uint32 losses               # losses of all visual information
uint32 learning_steps       # learning decisions (the paper's actions); learning time = x 0.2 s
uint32 search_steps         # steps of the hand-coded search
uint32 attempts             # sender: mating attempts (action 0, face visible, |bearing| <= pi/4)
uint32[25] face             # face-visible states per cell of Fig 4: [angle bin * 5 + size bin]
