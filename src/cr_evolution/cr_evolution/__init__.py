"""Embodied evolution in Cyber Rodent colonies: genome, selection, reproduction, the engine."""
