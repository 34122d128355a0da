# Start or end of a mating trial, published by the simulator on /trial_event. The learners
# keep their own books of the trial and publish them (TrialBooks on <ns>/learner/trial).

uint8 START = 1
uint8 END = 2

std_msgs/Header header      # sim time of the event
uint8 kind                  # START or END
uint32 trial                # trial index, from 0
uint32 steps                # END: control steps of the trial (the sender's camera frames)
bool truncated              # END: the trial ended without a mating (step cap, or aborted)
