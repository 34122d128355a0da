# The learner's decision for one 200 ms control step, with its telemetry.

int8 NO_OPTION = -1
int8 ROTATE_TO_TARGET = 9
int8 MOVE_BACK = 10
int8 MOVE_FORWARD = 11

std_msgs/Header header  # stamp of the visual state the decision was made on
uint32 trial            # trial index, from 0
uint32 step             # control step within the run, from 0
uint8 action            # primitive action executed now: 0..8 = the paper's actions 1..9 (Table I)
int8 option             # option in progress (9..11) or NO_OPTION
bool searching          # true while the hand-coded search runs (vision lost, no learning)
bool learning           # true when this step counts as learning time
bool attempt            # true when the sender attempts to mate (action 0, face visible, |bearing| <= pi/4)
float64 beta            # inverse temperature used for this selection (eq. 7)
float64[] q_values      # Q(s, a) for every selectable action (9 primitives, then 3 options when enabled)
float64 td_error        # TD error of the update made at this step (eq. 4 or 8); NaN when none
float64 reward          # reward learned from at this step (0, or -1 on a loss of vision)
