"""A Cyber Rodent colony as a ROS 2 graph (cr_colony.world_node, cr_colony.agent_node)."""
