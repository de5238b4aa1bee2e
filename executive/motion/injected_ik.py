"""The ``ik-failure`` fault: IK finds no solution for a chosen action's keyframe.

Only the executing tree's generator is wrapped; the planners keep the clean one, so a plan is made
believing the action reachable and fails at execution, before anything moves, as a real solver
does on a keyframe a hair outside its tolerance.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from executive.config import MotionLimits
from executive.faults import FaultInjector
from executive.geometry import Matrix4
from executive.motion.generator import MotionGenerator
from executive.motion.kinematics import UnreachableError, UR5Kinematics
from executive.motion.trajectory import JointTrajectory, JointVector


class InjectedIKFailures(MotionGenerator):
    """A MotionGenerator whose keyframe IK (``move_to_pose``) fails when the injector says so."""

    def __init__(
        self,
        kinematics: UR5Kinematics,
        limits: MotionLimits,
        control_rate_hz: float,
        faults: FaultInjector,
        now_s: Callable[[], float],
    ) -> None:
        super().__init__(kinematics, limits, control_rate_hz)
        self._faults = faults
        self._now_s = now_s

    def move_to_pose(
        self, q_start: JointVector, T_base_tool_goal: Matrix4, q_seed: JointVector | None = None
    ) -> JointTrajectory:
        if self._faults.fires("ik-failure"):
            p = np.round(T_base_tool_goal[:3, 3], 3).tolist()
            self._faults.record(self._now_s(), "ik-failure", f"no IK solution injected for tool0 at {p}")
            raise UnreachableError(f"injected IK failure: no solution for tool0 at {p} m")
        return super().move_to_pose(q_start, T_base_tool_goal, q_seed)
