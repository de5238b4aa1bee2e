"""Plans are data: frozen actions with their keyframes, scored by the planner, executed by behaviours.

Keyframes are tool0 poses in the robot's ``base`` frame (``T_base_tool``), so a behaviour can turn them
into trajectories without knowing where the table is. Table-frame points are kept beside them for
reports and prediction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from executive.geometry import Matrix4, make_transform, matrix_from_quat_xyzw, quat_xyzw_from_matrix
from executive.motion.trajectory import JointVector
from executive.world import WorldState


@dataclass(frozen=True)
class ToolPose:
    """A hashable ``T_base_tool``: position (m) and quaternion (x, y, z, w)."""

    p_base_tool: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]

    @classmethod
    def from_matrix(cls, T_base_tool: Matrix4) -> ToolPose:
        p = T_base_tool[:3, 3]
        return cls((float(p[0]), float(p[1]), float(p[2])), quat_xyzw_from_matrix(T_base_tool[:3, :3]))

    def matrix(self) -> Matrix4:
        return make_transform(matrix_from_quat_xyzw(self.quat_xyzw), np.array(self.p_base_tool))


@dataclass(frozen=True)
class PushKeyframes:
    """Approach (above the start) -> push start (down) -> push end (line) -> retract (up)."""

    approach: ToolPose
    push_start: ToolPose
    push_end: ToolPose
    retract: ToolPose


@dataclass(frozen=True)
class PickPlaceKeyframes:
    pregrasp: ToolPose
    grasp: ToolPose
    preplace: ToolPose
    place: ToolPose


@dataclass(frozen=True)
class PushAction:
    object_id: int
    p_table_start: tuple[float, float]
    p_table_end: tuple[float, float]
    speed_mps: float
    keyframes: PushKeyframes
    group: tuple[int, ...] = ()  # a group push: the objects whose middle it drives to the goal centre
    kind: Literal["push"] = "push"


@dataclass(frozen=True)
class PickPlaceAction:
    object_id: int
    p_table_pick: tuple[float, float]
    p_table_place: tuple[float, float]
    keyframes: PickPlaceKeyframes
    kind: Literal["pick"] = "pick"


Action = PushAction | PickPlaceAction


@dataclass(frozen=True)
class ScoredAction:
    """An action and what the planner predicts the table will look like after it."""

    action: Action
    predicted: WorldState
    predicted_heuristic: float


@dataclass(frozen=True)
class Plan:
    chosen: ScoredAction
    candidates: tuple[ScoredAction, ...]
    planner: str
    planning_time_s: float  # wall time spent choosing, reported beside robot time


ActionKey = tuple[str, int]
"""(kind, object_id): how the tree names an action it has given up on, e.g. ("pick", 3)."""


def action_key(action: Action) -> ActionKey:
    return (action.kind, action.object_id)


class PlanningError(RuntimeError):
    """No action can be proposed (nothing left to do, or every candidate is impossible)."""


class Planner(Protocol):
    name: str

    def plan(
        self, world: WorldState, rng: np.random.Generator, excluded: frozenset[ActionKey] = frozenset(),
        q_start: JointVector | None = None,
    ) -> Plan:
        """Choose the next action for ``world``; ``rng`` is the episode's one generator.

        ``excluded`` names actions that failed in execution since the last success; the planner must
        not propose them again (it falls back to the next-best candidate). ``q_start`` is where the arm
        is (joints, rad) when it is not home: after a push it rests elsewhere, after a chained pick it
        goes straight on from the place (the chosen action must be feasible from there).
        """
        ...
