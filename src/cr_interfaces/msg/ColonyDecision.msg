# One colony robot's agent's decision for a control step, answering a ColonyView.

uint8 FORAGE = 0
uint8 MATE = 1

std_msgs/Header header  # stamp of the view decided on
uint64 step             # the view's step
uint32 agent            # the agent that decided
uint8 action            # primitive action: 0..8 = the paper's actions 1..9 (Table I)
bool attempt            # the mate learner attempts to mate (action 0 towards a face)
uint8 behaviour         # FORAGE or MATE: the behaviour its energy selected
