# Start or end of a mating trial, published by the simulator.

uint8 START = 1
uint8 END = 2

std_msgs/Header header      # sim time of the event
uint8 kind                  # START or END
uint32 trial                # trial index, from 0
uint32 steps                # END: control steps of the trial (learning and search)
float64[2] reward           # reward per robot over the trial (+1 mating, -1 per loss of vision); sender first
uint32[2] actions           # learning decisions per robot during the trial
float64[2] learning_time    # s, learning time per robot during the trial (learning steps x 0.2 s)
bool truncated              # true when the trial hit the step cap without a mating
