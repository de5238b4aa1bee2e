"""Can the arm do an action? Kinematic reachability of its keyframes, chained as the robot would go.

IK is solved keyframe by keyframe, each seeded from the previous solution (the first from home), so a
pose reachable only on another branch, or a push line that the wrist cannot follow without flipping,
fails here rather than halfway through the motion. Nothing is cached between calls: the answer
depends only on the action and the home joints. Collisions are not checked yet.
"""

from __future__ import annotations

import logging
from typing import Protocol

import numpy as np

from executive.motion.generator import MotionGenerator
from executive.motion.trajectory import JointVector, TrajectoryError
from executive.planning.actions import Action, PickPlaceAction, PushAction, ToolPose

log = logging.getLogger(__name__)

PUSH_LINE_SAMPLES = 5  # intermediate points checked between push start and push end
# Between consecutive samples of a straight line the joints move smoothly; a larger change means the
# IK jumped to another solution (the wrist flipping), which the linear move could not follow.
MAX_JOINT_JUMP_RAD = 1.0


class FeasibilityCheck(Protocol):
    def ok(self, action: Action) -> bool: ...


class AlwaysFeasible:
    """Accepts every action: for planners tested where the arm does not matter."""

    def ok(self, action: Action) -> bool:
        return True


def _interpolate(a: ToolPose, b: ToolPose, fraction: float) -> ToolPose:
    """Same orientation as ``a`` (a push keeps it fixed), position on the segment."""
    p = (1.0 - fraction) * np.asarray(a.p_base_tool) + fraction * np.asarray(b.p_base_tool)
    return ToolPose((float(p[0]), float(p[1]), float(p[2])), a.quat_xyzw)


def keyframe_chain(action: Action) -> tuple[tuple[ToolPose, bool], ...]:
    """Poses in execution order, each flagged True when reached by a straight line from the previous."""
    if isinstance(action, PushAction):
        k = action.keyframes
        line = tuple(
            (_interpolate(k.push_start, k.push_end, i / (PUSH_LINE_SAMPLES + 1)), True)
            for i in range(1, PUSH_LINE_SAMPLES + 1)
        )
        return ((k.approach, False), (k.push_start, True), *line, (k.push_end, True), (k.retract, True))
    assert isinstance(action, PickPlaceAction)
    g = action.keyframes
    return (
        (g.pregrasp, False),
        (g.grasp, True),
        (g.pregrasp, True),
        (g.preplace, False),
        (g.place, True),
        (g.preplace, True),
    )


class ReachabilityCheck:
    """IK of every keyframe (and points along the push line), seeded along the chain.

    The first keyframe is seeded as the behaviours seed it: a pick from the home joints, a push's
    approach from ``push_seed_joints`` (robot.push_posture_joints_rad; home when not given).
    """

    def __init__(
        self,
        motion: MotionGenerator,
        home_joints: JointVector | tuple[float, ...],
        push_seed_joints: JointVector | tuple[float, ...] | None = None,
    ) -> None:
        self._kinematics = motion.kinematics
        self._home = np.asarray(home_joints, dtype=np.float64)
        seed = home_joints if push_seed_joints is None else push_seed_joints
        self._push_seed = np.asarray(seed, dtype=np.float64)

    def solve(self, action: Action) -> tuple[JointVector, ...]:
        """Joint solutions along the chain; raises TrajectoryError (UnreachableError) when infeasible."""
        q = self._push_seed if isinstance(action, PushAction) else self._home
        solutions: list[JointVector] = []
        for pose, linear in keyframe_chain(action):
            q_next = self._kinematics.ik(pose.matrix(), q)
            jump = float(np.max(np.abs(q_next - q)))
            if linear and jump > MAX_JOINT_JUMP_RAD:
                raise TrajectoryError(
                    f"joint jump of {jump:.2f} rad on a straight segment to p_base={pose.p_base_tool}"
                )
            solutions.append(q_next)
            q = q_next
        return tuple(solutions)

    def ok(self, action: Action) -> bool:
        try:
            self.solve(action)
        except TrajectoryError as err:
            log.debug("%s on object %d infeasible: %s", action.kind, action.object_id, err)
            return False
        return True
