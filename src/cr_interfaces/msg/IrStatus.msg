# What one robot's IR link did with one input, published after every input it handles. The
# lockstep simulator, which is only the IR channel, knows from these when the IR activity of a
# control step has settled: each link has handled the step's decision, every frame a link sent
# in the step has reached the channel, and every frame the channel relayed has been handled.

uint8 DECISION = 1   # the input was the learner's decision
uint8 FRAME = 2      # the input was a frame from ir/rx
uint8 TIMER = 3      # a pending handshake timed out

std_msgs/Header header   # the input's stamp: the decision's, the frame's, or the clock's
uint64 epoch             # the link's session epoch, as in its frames (new at each start)
uint8 input              # DECISION, FRAME or TIMER
uint8 rx_from            # FRAME: from_id, sequence and kind of the frame handled
uint32 rx_sequence
uint8 rx_kind
uint32[] tx_sequences    # the frames sent for this input: sequence and kind of each
uint8[] tx_kinds
uint32 frames_sent       # frames published on ir/tx in this epoch
uint32 frames_received   # frames taken from ir/rx in this epoch (accepted or rejected)
uint32 matings           # handshakes ended in a mating in this epoch
bool pending             # a handshake waits for an answer
