"""Bringup of the mating task: the graph described once, the launcher, launch files, parameters, the live view."""
