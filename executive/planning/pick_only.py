"""The paper's baseline (Pick&Place): pick-and-place only, the misplaced objects in random order."""

from __future__ import annotations

import logging
import time

import numpy as np

from executive.config import RunConfig
from executive.planning.actions import Plan, PlanningError, ScoredAction
from executive.planning.feasibility import FeasibilityCheck
from executive.planning.greedy import PLACE_TIERS, PlaceTier, sample_place_spot
from executive.planning.keyframes import KeyframeBuilder
from executive.world import WorldState

log = logging.getLogger(__name__)


class PickOnlyPlanner:
    """Picks a random misplaced object (the episode's rng) and places it at a random free goal spot.

    The misplaced objects are shuffled once per call; the first whose pick-and-place has a free spot
    and is reachable is chosen, so an unreachable object does not end the run while others remain.
    """

    def __init__(
        self,
        keyframes: KeyframeBuilder,
        feasibility: FeasibilityCheck,
        config: RunConfig,
        name: str = "pick-only",
        place_tiers: tuple[PlaceTier, ...] = PLACE_TIERS,
    ) -> None:
        self.name = name
        self._place_tiers = place_tiers
        self._keyframes = keyframes
        self._feasibility = feasibility
        self._config = config

    def plan(self, world: WorldState, rng: np.random.Generator) -> Plan:
        t0 = time.perf_counter()
        misplaced = world.misplaced()
        if not misplaced:
            raise PlanningError("every object is already in its goal region")
        for index in rng.permutation(len(misplaced)):
            object_id = misplaced[int(index)]
            spot = sample_place_spot(world, object_id, self._config, rng, self._place_tiers)
            if spot is None:
                log.debug("pick of object %d: no free spot in its goal", object_id)
                continue
            action = self._keyframes.pick_place(object_id, world.object(object_id).p_table_object, spot)
            if not self._feasibility.ok(action):
                continue
            after = world.with_objects(
                tuple(o.moved_to(spot) if o.object_id == object_id else o for o in world.objects)
            )
            chosen = ScoredAction(action, after, after.heuristic())
            return Plan(chosen, (chosen,), self.name, time.perf_counter() - t0)
        raise PlanningError(f"no feasible pick-and-place for misplaced objects {misplaced}")
