"""Plan: ask a named planner for the next action and put the plan on the blackboard for execution."""

from __future__ import annotations

from typing import Any

from py_trees.common import Access, Status

from executive.behaviours.base import PLAN_KEY, WORLD_KEY, ContextBehaviour
from executive.planning.actions import Planner, PlanningError

PLANNER_NAMES = ("greedy", "pick-only")


class Plan(ContextBehaviour):
    """Planning is synchronous (the robot is at home, nothing to poll); its wall time is in the Plan."""

    def __init__(self, name: str | None = None, planner: str = "greedy") -> None:
        super().__init__(name or "Plan")
        self.planner_name = planner
        self._register(WORLD_KEY, Access.READ)
        self._register(PLAN_KEY, Access.WRITE)

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if self.planner_name not in self.context.planners:
            known = ", ".join(sorted(self.context.planners)) or "none"
            raise KeyError(f"{self.name}: no planner {self.planner_name!r} in the context (have: {known})")
        self._blackboard.unset(PLAN_KEY)

    @property
    def planner(self) -> Planner:
        return self.context.planners[self.planner_name]

    def initialise(self) -> None:
        # A failed attempt must not leave the previous action around for the execution branch.
        self._blackboard.unset(PLAN_KEY)

    def update(self) -> Status:
        world = self.read_world()
        if world is None:
            return self.fail("nothing perceived yet")
        heuristic_before = world.heuristic()
        try:
            plan = self.planner.plan(world, self.context.rng)
        except PlanningError as err:
            return self.fail(f"{self.planner_name} planner: {err}")
        self._blackboard.set(PLAN_KEY, plan)
        self.context.log.record_plan(plan, heuristic_before, self.now_s())
        chosen = plan.chosen
        self.feedback_message = (
            f"{chosen.action.kind} object {chosen.action.object_id}: h {heuristic_before:.3f} -> "
            f"{chosen.predicted_heuristic:.3f} m ({len(plan.candidates)} candidates)"
        )
        return Status.SUCCESS
