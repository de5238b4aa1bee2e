"""Perception: from the sensors (or the simulator's truth) to a :class:`executive.world.WorldState`."""
