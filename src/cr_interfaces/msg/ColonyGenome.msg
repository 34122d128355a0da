# What a colony robot received over IR in a mating (cr_colony.genes_ir): its partner's genome,
# or why it refused it; reported to the colony's simulator (<ns>/colony/genome), which makes
# the offspring from it.

std_msgs/Header header  # stamp: the mating's step
uint64 step             # the mating's control step
uint32 agent            # the agent that received it
int32 partner           # the partner's robot index (0 = /cr1)
bool accepted           # false: refused (too large, not JSON, another version, out of range)
string reason           # why it was refused ('' when accepted)
float64[] genome        # the genes received (cr_evolution.genome.GENE_NAMES order); empty when
                        # refused
