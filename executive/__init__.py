"""Behaviour-tree task executive: sort red and blue cylinders with forearm pushes and pick-and-place."""

__version__ = "0.1.0"
