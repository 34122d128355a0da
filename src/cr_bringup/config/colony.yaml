# The parameters every node of a colony's graph shares (cr_bringup.colony_graph); each node
# gets the run's own (configuration, seed, colony, steps, state files) in a file after this.
/**:
  ros__parameters:
    use_sim_time: false
