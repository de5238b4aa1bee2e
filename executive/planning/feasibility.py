"""Can the arm do an action? Kinematic reachability of its keyframes, chained as the robot would go.

IK is solved keyframe by keyframe, each seeded from the previous solution (the first from home), so a
pose reachable only on another branch, or a push line that the wrist cannot follow without flipping,
fails here rather than halfway through the motion. With a :class:`TableClearance`, every keyframe
solution and points along every joint move (from where the arm starts to the first keyframe, between
keyframes reached by joint moves, and on to the arm's rest after the action; ruckig's
phase-synchronised moves are straight lines in joint space) must keep the arm's collision geometry off
the table; with a :class:`SelfCollision`, the same configurations must keep the links (and the
gripper) apart. Nothing is cached between calls: the answer depends only on the action and the start
and rest postures. Objects are the push line search's concern
(:mod:`executive.planning.push_lines`), where the arm comes down among them.
"""

from __future__ import annotations

import logging
from typing import Protocol

import numpy as np

from executive.config import TableConfig
from executive.geometry import Matrix4
from executive.motion.collision import ArmGeometry
from executive.motion.generator import MotionGenerator
from executive.motion.self_collision import SelfCollision
from executive.motion.trajectory import JointVector, TrajectoryError
from executive.planning.actions import Action, PickPlaceAction, PushAction, ToolPose

log = logging.getLogger(__name__)

PUSH_LINE_SAMPLES = 5  # intermediate points checked between push start and push end
# Between consecutive samples of a straight line the joints move smoothly; a larger change means the
# IK jumped to another solution (the wrist flipping), which the linear move could not follow.
MAX_JOINT_JUMP_RAD = 1.0
TABLE_CLEARANCE_M = 0.005  # collision geometry over the table must stay this far above its top
JOINT_MOVE_SAMPLES = 8  # configurations checked inside each joint move


class TableClearance:
    """How low the arm reaches over the table, from its collision geometry (not the tool point)."""

    def __init__(
        self,
        geometry: ArmGeometry,
        T_table_base: Matrix4,
        table: TableConfig,
        clearance_m: float = TABLE_CLEARANCE_M,
    ) -> None:
        self._geometry = geometry
        self._T_table_base = np.asarray(T_table_base, dtype=np.float64)
        self._bounds = table.bounds()
        self.clearance_m = clearance_m

    def lowest(self, q: JointVector) -> tuple[float, str]:
        """Lowest height above the table top of any collision point over the table, and its link."""
        x_min, x_max, y_min, y_max = self._bounds
        R, t = self._T_table_base[:3, :3], self._T_table_base[:3, 3]
        lowest, where = float("inf"), ""
        for name, points_base in self._geometry.points_base(q).items():
            p = points_base @ R.T + t
            over = (p[:, 0] >= x_min) & (p[:, 0] <= x_max) & (p[:, 1] >= y_min) & (p[:, 1] <= y_max)
            if np.any(over):
                z = float(np.min(p[over, 2]))
                if z < lowest:
                    lowest, where = z, name
        return lowest, where

    def check(self, q: JointVector, where: str) -> None:
        z, link = self.lowest(q)
        if z < self.clearance_m:
            raise TrajectoryError(f"{link} {z:.3f} m above the table top at {where}")


class FeasibilityCheck(Protocol):
    def ok(self, action: Action, q_start: JointVector | None = None) -> bool:
        """Can the arm do ``action`` starting at ``q_start`` (home when None)?"""
        ...


class AlwaysFeasible:
    """Accepts every action: for planners tested where the arm does not matter."""

    def ok(self, action: Action, q_start: JointVector | None = None) -> bool:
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
    approach from ``push_seed_joints`` (robot.push_posture_joints_rad; home when not given), so the
    solutions do not depend on where the arm starts. The joint moves in and out of an action do: from
    the arm's start (home unless given) to the first keyframe, and from the last one to where the arm
    rests after it (:meth:`rest_after`: ``push_rest_joints`` after a push when given, else home).
    """

    def __init__(
        self,
        motion: MotionGenerator,
        home_joints: JointVector | tuple[float, ...],
        push_seed_joints: JointVector | tuple[float, ...] | None = None,
        table: TableClearance | None = None,
        self_collision: SelfCollision | None = None,
        push_rest_joints: JointVector | tuple[float, ...] | None = None,
    ) -> None:
        self._kinematics = motion.kinematics
        self._self_collision = self_collision
        self._home = np.asarray(home_joints, dtype=np.float64)
        seed = home_joints if push_seed_joints is None else push_seed_joints
        self._push_seed = np.asarray(seed, dtype=np.float64)
        # The same object as home when there is no push rest: rest_after's callers tell them apart by
        # identity (home after a push labels, prices and checks its move as "home").
        self._push_rest = (self._home if push_rest_joints is None
                           else np.asarray(push_rest_joints, dtype=np.float64))
        self._table = table

    @property
    def home(self) -> JointVector:
        return self._home

    def rest_after(self, action: Action) -> JointVector:
        """Where the tree sends the arm after ``action`` succeeds (and perceives from)."""
        return self._push_rest if isinstance(action, PushAction) else self._home

    def solve(self, action: Action) -> tuple[JointVector, ...]:
        """Joint solutions along the chain, the joint moves between keyframes checked; raises
        TrajectoryError (UnreachableError) when infeasible. The moves in and out are
        :meth:`check_transfers`' (:meth:`solve_from` does both)."""
        seed = self._push_seed if isinstance(action, PushAction) else self._home
        q_arm: JointVector | None = None
        solutions: list[JointVector] = []
        for pose, linear in keyframe_chain(action):
            q_next = self._kinematics.ik(pose.matrix(), seed)
            jump = float(np.max(np.abs(q_next - seed)))
            if linear and jump > MAX_JOINT_JUMP_RAD:
                raise TrajectoryError(
                    f"joint jump of {jump:.2f} rad on a straight segment to p_base={pose.p_base_tool}"
                )
            if not linear and q_arm is not None:
                self._check_joint_move(q_arm, q_next, f"the joint move to p_base={pose.p_base_tool}")
            self._check(q_next, f"p_base={pose.p_base_tool}")
            solutions.append(q_next)
            seed = q_arm = q_next
        return tuple(solutions)

    def check_transfers(
        self, action: Action, joints: tuple[JointVector, ...], q_start: JointVector | None = None
    ) -> None:
        """The joint moves from ``q_start`` (home when None) to the first keyframe and from the last
        to the rest after ``action`` (and home: a push predicted to end the run goes home); raises
        TrajectoryError."""
        start = self._home if q_start is None else np.asarray(q_start, dtype=np.float64)
        where = "home" if q_start is None else "the arm's start"
        self._check_joint_move(start, joints[0], f"the joint move from {where} to the first keyframe")
        rest = self.rest_after(action)
        if rest is not self._home:  # the push rest; home after the push that ends the run
            self._check_joint_move(joints[-1], rest, "the joint move to the push rest")
        self._check_joint_move(joints[-1], self._home, "the joint move home")

    def solve_from(self, action: Action, q_start: JointVector | None = None) -> tuple[JointVector, ...]:
        joints = self.solve(action)
        self.check_transfers(action, joints, q_start)
        return joints

    def _check(self, q: JointVector, where: str) -> None:
        if self._table is not None:
            self._table.check(q, where)
        if self._self_collision is not None:
            self._self_collision.check(q, where)

    def _check_joint_move(self, q_from: JointVector, q_to: JointVector, where: str) -> None:
        if self._table is None and self._self_collision is None:
            return
        for i in range(1, JOINT_MOVE_SAMPLES + 1):
            fraction = i / (JOINT_MOVE_SAMPLES + 1)
            self._check((1.0 - fraction) * q_from + fraction * q_to, where)

    def ok(self, action: Action, q_start: JointVector | None = None) -> bool:
        try:
            self.solve_from(action, q_start)
        except TrajectoryError as err:
            log.debug("%s on object %d infeasible: %s", action.kind, action.object_id, err)
            return False
        return True
