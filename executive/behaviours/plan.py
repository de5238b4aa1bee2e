"""Plan: ask a named planner for the next action and put the plan on the blackboard for execution."""

from __future__ import annotations

from typing import Any, cast

from py_trees.common import Access, Status

from executive.behaviours.base import EXCLUDED_KEY, PLAN_KEY, WORLD_KEY, ContextBehaviour
from executive.planning.actions import ActionKey, Planner, PlanningError, action_key

PLANNER_NAMES = ("greedy", "pick-only")


class Plan(ContextBehaviour):
    """Planning is synchronous (the robot is at home, nothing to poll); its wall time is in the Plan."""

    def __init__(self, name: str | None = None, planner: str = "greedy") -> None:
        super().__init__(name or "Plan")
        self.planner_name = planner
        self._register(WORLD_KEY, Access.READ)
        self._register(PLAN_KEY, Access.WRITE)
        self._register(EXCLUDED_KEY, Access.WRITE)
        self._last_key: ActionKey | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if self.planner_name not in self.context.planners:
            known = ", ".join(sorted(self.context.planners)) or "none"
            raise KeyError(f"{self.name}: no planner {self.planner_name!r} in the context (have: {known})")
        self._blackboard.unset(PLAN_KEY)
        self._blackboard.unset(EXCLUDED_KEY)
        self._last_key = None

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
        excluded = self._excluded()
        try:
            plan = self.planner.plan(world, self.context.rng, excluded)
        except PlanningError as err:
            return self.fail(f"{self.planner_name} planner: {err}")
        self._blackboard.set(PLAN_KEY, plan)
        self._last_key = action_key(plan.chosen.action)
        self.context.log.record_plan(plan, heuristic_before, self.now_s())
        chosen = plan.chosen
        self.feedback_message = (
            f"{chosen.action.kind} object {chosen.action.object_id}: h {heuristic_before:.3f} -> "
            f"{chosen.predicted_heuristic:.3f} m ({len(plan.candidates)} candidates"
            + (f", {len(excluded)} excluded)" if excluded else ")")
        )
        return Status.SUCCESS

    def _excluded(self) -> frozenset[ActionKey]:
        """Actions given up on since the last success; a success changes the table, so it clears them."""
        excluded = cast("frozenset[ActionKey]", self._read(EXCLUDED_KEY) or frozenset())
        if self._last_key is not None and self._last_key not in excluded and excluded:
            excluded = frozenset()
            self._blackboard.set(EXCLUDED_KEY, excluded)
        return excluded


class MarkActionFailed(ContextBehaviour):
    """Recovery: exclude the plan's action from planning until another action succeeds.

    Without it a deterministic planner proposes the same failing action on the next step, forever.
    """

    def __init__(self, name: str | None = None) -> None:
        super().__init__(name or "Mark Action Failed")
        self._register(PLAN_KEY, Access.READ)
        self._register(EXCLUDED_KEY, Access.WRITE)

    def update(self) -> Status:
        plan = self.read_plan()
        if plan is None:
            self.feedback_message = "no plan: nothing to exclude"
            return Status.SUCCESS
        key = action_key(plan.chosen.action)
        excluded = cast("frozenset[ActionKey]", self._read(EXCLUDED_KEY) or frozenset())
        self._blackboard.set(EXCLUDED_KEY, excluded | {key})
        self.feedback_message = f"excluded {key[0]} of object {key[1]} until an action succeeds"
        return Status.SUCCESS
