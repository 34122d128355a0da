"""What every node and core of the project shares: the node base, parameters, observation types, robot constants, seeding."""
