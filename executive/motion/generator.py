"""The one place that turns motion requests (joint goal, tool pose, tool line) into trajectories.

Planners call it to check feasibility and to get durations; behaviours call it to get what the driver
executes. Both get the same immutable trajectories, so what was costed is what runs.
"""

from __future__ import annotations

from executive.config import MotionLimits
from executive.geometry import Matrix4
from executive.motion.cartesian import plan_linear_move
from executive.motion.joint_trajectory import RuckigJointTrajectory, as_joint_vector
from executive.motion.kinematics import UR5Kinematics
from executive.motion.trajectory import JointTrajectory, JointVector, TrajectoryError


class MotionGenerator:
    """Joint moves (ruckig, rest to rest) and straight tool lines for one UR5 under ``limits``."""

    def __init__(self, kinematics: UR5Kinematics, limits: MotionLimits, control_rate_hz: float) -> None:
        if not control_rate_hz > 0:
            raise ValueError(f"control_rate_hz must be > 0, got {control_rate_hz}")
        self.kinematics = kinematics
        self.limits = limits
        self.control_rate_hz = float(control_rate_hz)

    def _checked(self, q: JointVector | tuple[float, ...], name: str) -> JointVector:
        arr = as_joint_vector(q, name)
        if not self.kinematics.within_limits(arr):
            raise TrajectoryError(
                f"{name} {arr} is outside the joint limits "
                f"[{self.kinematics.lower_limits_rad}, {self.kinematics.upper_limits_rad}]"
            )
        return arr

    def joint_move(self, q_start: JointVector, q_goal: JointVector) -> JointTrajectory:
        """Time-optimal rest-to-rest move, a straight line in joint space."""
        return RuckigJointTrajectory(self._checked(q_start, "q_start"), self._checked(q_goal, "q_goal"),
                                     self.limits)

    def move_to_pose(
        self, q_start: JointVector, T_base_tool_goal: Matrix4, q_seed: JointVector | None = None
    ) -> JointTrajectory:
        """Joint move to the IK solution nearest ``q_seed`` (default ``q_start``) on the seed's branch.

        A separate seed lets a motion change branch on purpose: the push posture (wrist up) is not on
        the branch of the overhead home posture, and IK seeded from home would put the wrist in the table.
        Raises UnreachableError.
        """
        q0 = self._checked(q_start, "q_start")
        seed = q0 if q_seed is None else self._checked(q_seed, "q_seed")
        return self.joint_move(q0, self.kinematics.ik(T_base_tool_goal, seed))

    def linear_move(
        self, q_start: JointVector, T_base_tool_goal: Matrix4, speed_mps: float | None = None
    ) -> JointTrajectory:
        """Straight tool line from fk(q_start) at ``speed_mps`` (default: limits.linear_speed_mps)."""
        speed = self.limits.linear_speed_mps if speed_mps is None else speed_mps
        return plan_linear_move(
            self.kinematics, self._checked(q_start, "q_start"), T_base_tool_goal, self.limits, speed,
            self.control_rate_hz,
        )
