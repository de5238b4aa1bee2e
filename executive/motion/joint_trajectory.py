"""Rest-to-rest joint moves, time-optimal under UR-like velocity, acceleration and jerk limits (ruckig).

Phase synchronisation makes every joint follow a scaled copy of the slowest joint's profile, so the
move is a straight line in joint space: it cannot overshoot either end (no joint-limit surprises) and
the swept configurations are exactly the segment between the two, which keeps collision checks simple.
For rest-to-rest moves this costs nothing: the duration equals the plain time-synchronised optimum.
"""

from __future__ import annotations

import numpy as np
import ruckig

from executive.config import MotionLimits
from executive.motion.trajectory import JointVector, TrajectoryError

N_JOINTS = 6


def as_joint_vector(q: JointVector | tuple[float, ...], name: str) -> JointVector:
    """A fresh read-only float vector of six joint values; ``name`` goes into the error."""
    arr = np.array(q, dtype=np.float64).reshape(-1)
    if arr.shape != (N_JOINTS,):
        raise TrajectoryError(f"{name}: expected {N_JOINTS} joint values, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise TrajectoryError(f"{name}: joint values must be finite, got {arr}")
    arr.flags.writeable = False
    return arr


class RuckigJointTrajectory:
    """A jerk-limited rest-to-rest move from ``q_start`` to ``q_end``, planned once at construction."""

    def __init__(self, q_start: JointVector, q_end: JointVector, limits: MotionLimits) -> None:
        self._q_start = as_joint_vector(q_start, "q_start")
        self._q_end = as_joint_vector(q_end, "q_end")
        inp = ruckig.InputParameter(N_JOINTS)
        zeros = [0.0] * N_JOINTS
        inp.current_position = self._q_start.tolist()
        inp.current_velocity = zeros
        inp.current_acceleration = zeros
        inp.target_position = self._q_end.tolist()
        inp.target_velocity = zeros
        inp.target_acceleration = zeros
        inp.max_velocity = [limits.joint_velocity_radps] * N_JOINTS
        inp.max_acceleration = [limits.joint_acceleration_radps2] * N_JOINTS
        inp.max_jerk = [limits.joint_jerk_radps3] * N_JOINTS
        inp.synchronization = ruckig.Synchronization.Phase
        self._trajectory = ruckig.Trajectory(N_JOINTS)
        result = ruckig.Ruckig(N_JOINTS).calculate(inp, self._trajectory)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise TrajectoryError(
                f"ruckig could not plan {self._q_start} -> {self._q_end}: {result}"
            )
        self._duration_s = float(self._trajectory.duration)

    @property
    def duration_s(self) -> float:
        return self._duration_s

    @property
    def q_start(self) -> JointVector:
        return self._q_start

    @property
    def q_end(self) -> JointVector:
        return self._q_end

    def sample(self, t_s: float) -> tuple[JointVector, JointVector]:
        # The ends are returned exactly (not ruckig's last-ulp approximation), at rest.
        if t_s <= 0.0:
            return self._q_start.copy(), np.zeros(N_JOINTS)
        if t_s >= self._duration_s:
            return self._q_end.copy(), np.zeros(N_JOINTS)
        q, qd, _ = self._trajectory.at_time(t_s)
        return np.array(q, dtype=np.float64), np.array(qd, dtype=np.float64)

    def __repr__(self) -> str:
        return f"RuckigJointTrajectory(duration_s={self._duration_s:.3f}, q_end={np.round(self._q_end, 3)})"
