# What happened to a colony robot's agent at a step, sent by the colony simulator to the robot
# (<ns>/colony/event) in order: the agent learns from it (a mating or a capture ends the
# episode of the learner that was active with +1, and a mating's genomes cross over IR) or is
# born (its genome).

uint8 MATED = 1
uint8 BORN = 2
uint8 CAPTURED = 3

std_msgs/Header header  # stamp: the step's time
uint64 step             # control step at which it happened
uint32 sequence         # from 1, per robot: the robot applies them in this order, each once
uint8 kind              # MATED, BORN or CAPTURED
uint32 agent            # the agent it happened to (BORN: the newborn)
int32 other             # MATED: the partner's robot index; BORN: the parent's (-1: none)
bool initiator          # MATED: this robot attempted: it starts the IR handshake that carries
                        # the genomes (cr_colony.genes_ir)
float64[] genome        # BORN: the newborn's genes (cr_evolution.genome.GENE_NAMES order)
