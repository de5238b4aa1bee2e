"""Task planning: the action set, outcome prediction in pymunk, and the planners that choose."""
