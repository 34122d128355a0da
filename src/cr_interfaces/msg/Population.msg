# A colony's population: each robot's agent, energy and genome (the colony simulator's
# /colony/population, latched; at every report and at the end).

std_msgs/Header header     # stamp: the step's time
uint64 step                # control step of the colony
string[] robots            # namespaces, in robot order
uint32[] agent             # per robot: the agent that lives in it
bool[] alive               # per robot
float64[] energy           # per robot, [0, 1]
string[] gene_names        # cr_evolution.genome.GENE_NAMES
float64[] genomes          # per robot, its agent's genes: len(robots) x len(gene_names), row-major
uint64 matings             # the colony's totals so far
uint64 births
uint64 deaths
uint64 captures
uint64 genomes_rejected    # genomes received in a mating and refused (out of range)
uint32 windows             # report windows closed so far (one each evolution.report_steps)
string[] report_names      # the columns of a report row: cr_evolution.engine.REPORT_NAMES,
                           # then <gene>_mean and <gene>_sd of every gene over the live agents
float64[] report           # the row of the window that closed at this step, as the array
                           # engine's report (NaN: no live agent); empty when none closed
