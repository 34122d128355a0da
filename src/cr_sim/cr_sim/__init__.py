"""The simulator that stands in for the hardware: world, camera, trial procedure, simulator node."""
