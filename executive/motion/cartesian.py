"""Straight Cartesian tool lines (pushes, approaches, lifts), solved by IK at every control step.

The tool follows the segment between two poses at constant speed: a 1-DoF path parameter s is planned
rest-to-rest with ruckig under the linear speed/acceleration/jerk limits, so the cruise phase is exactly
the requested speed (what a push model assumes). Position is interpolated linearly and orientation by
slerp. IK runs at every control sample, seeded with the previous sample, so the whole line stays on the
start configuration's branch; a line that cannot (a singularity, a joint limit, out of reach) is refused
rather than executed with a jump.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import ruckig
from numpy.typing import NDArray

from executive.config import MotionLimits
from executive.geometry import Matrix4
from executive.motion.joint_trajectory import N_JOINTS, as_joint_vector
from executive.motion.kinematics import UnreachableError, UR5Kinematics
from executive.motion.trajectory import JointVector, TrajectoryError

# A pure reorientation still needs a finite duration: one radian of tool rotation counts as this much
# path length, which bounds the tool's angular speed at speed_mps / _ROTATION_RADIUS_M.
_ROTATION_RADIUS_M = 0.1
_MIN_PATH_M = 1e-9
# Cartesian lines may move joints faster than joint moves do (UR's moveL does too), up to this factor
# of MotionLimits.joint_velocity_radps, and never faster than the UR5's hardware limit of pi rad/s.
LINE_JOINT_SPEED_FACTOR = 3.0
UR5_HARDWARE_JOINT_SPEED_RADPS = math.pi


def line_joint_speed_limit_radps(limits: MotionLimits) -> float:
    """Highest joint speed a Cartesian line may ask for before it is refused."""
    return min(UR5_HARDWARE_JOINT_SPEED_RADPS, LINE_JOINT_SPEED_FACTOR * limits.joint_velocity_radps)


class SampledJointTrajectory:
    """Joint positions at a fixed period from t = 0, linearly interpolated; at rest at both ends.

    Velocities are central finite differences of the samples (zero at the ends), interpolated too.
    """

    def __init__(self, q_samples: NDArray[np.float64], period_s: float) -> None:
        q = np.array(q_samples, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != N_JOINTS or q.shape[0] < 1:
            raise TrajectoryError(f"expected an (n, {N_JOINTS}) array of samples, got shape {q.shape}")
        if not period_s > 0:
            raise TrajectoryError(f"period_s must be > 0, got {period_s}")
        qd = np.zeros_like(q)
        if q.shape[0] > 2:
            qd[1:-1] = (q[2:] - q[:-2]) / (2.0 * period_s)
        q.flags.writeable = False
        qd.flags.writeable = False
        self._q: NDArray[np.float64] = q
        self._qd: NDArray[np.float64] = qd
        self._period_s = float(period_s)
        self._duration_s = float((q.shape[0] - 1) * self._period_s)

    @property
    def duration_s(self) -> float:
        return self._duration_s

    @property
    def period_s(self) -> float:
        return self._period_s

    @property
    def q_start(self) -> JointVector:
        q: JointVector = self._q[0]
        return q

    @property
    def q_end(self) -> JointVector:
        q: JointVector = self._q[-1]
        return q

    @property
    def positions(self) -> NDArray[np.float64]:
        """The (n, 6) read-only samples; sample k is at t = k * period_s."""
        return self._q

    def sample(self, t_s: float) -> tuple[JointVector, JointVector]:
        if t_s <= 0.0:
            return self._q[0].copy(), self._qd[0].copy()
        if t_s >= self._duration_s:
            return self._q[-1].copy(), self._qd[-1].copy()
        x = t_s / self._period_s
        i = min(int(x), self._q.shape[0] - 2)
        f = x - i
        q = (1.0 - f) * self._q[i] + f * self._q[i + 1]
        qd = (1.0 - f) * self._qd[i] + f * self._qd[i + 1]
        return q, qd

    def __repr__(self) -> str:
        return (
            f"SampledJointTrajectory(duration_s={self._duration_s:.3f}, samples={self._q.shape[0]}, "
            f"period_s={self._period_s:.4f})"
        )


def _path_profile(length_m: float, speed_mps: float, limits: MotionLimits) -> ruckig.Trajectory:
    """Rest-to-rest 1-DoF profile of the path parameter s over [0, length_m]."""
    inp = ruckig.InputParameter(1)
    inp.current_position = [0.0]
    inp.current_velocity = [0.0]
    inp.current_acceleration = [0.0]
    inp.target_position = [length_m]
    inp.target_velocity = [0.0]
    inp.target_acceleration = [0.0]
    inp.max_velocity = [speed_mps]
    inp.max_acceleration = [limits.linear_acceleration_mps2]
    inp.max_jerk = [limits.linear_jerk_mps3]
    traj = ruckig.Trajectory(1)
    result = ruckig.Ruckig(1).calculate(inp, traj)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise TrajectoryError(f"ruckig could not plan a {length_m:.4f} m path: {result}")
    return traj


def _fmt(p: NDArray[np.float64]) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in p) + ")"


def plan_linear_move(
    kinematics: UR5Kinematics,
    q_start: JointVector,
    T_base_tool_goal: Matrix4,
    limits: MotionLimits,
    speed_mps: float,
    control_rate_hz: float,
) -> SampledJointTrajectory:
    """Joint samples at ``control_rate_hz`` moving tool0 on a straight line from fk(q_start) to the goal.

    The duration is the ruckig profile's, rounded up to whole control periods (the tool rests at the
    goal for the remainder). Raises TrajectoryError (or its UnreachableError subclass) naming the first
    offending sample.
    """
    if not speed_mps > 0:
        raise TrajectoryError(f"speed_mps must be > 0, got {speed_mps}")
    if not control_rate_hz > 0:
        raise TrajectoryError(f"control_rate_hz must be > 0, got {control_rate_hz}")
    q0 = as_joint_vector(q_start, "q_start")
    if not kinematics.within_limits(q0):
        raise TrajectoryError(f"q_start {q0} is outside the joint limits")
    T_goal = np.asarray(T_base_tool_goal, dtype=np.float64)
    T_start = kinematics.fk(q0)
    p0, p1 = T_start[:3, 3], T_goal[:3, 3]
    R0 = T_start[:3, :3]
    w_rel = pin.log3(R0.T @ T_goal[:3, :3])  # rotation from start to goal, in the start tool frame
    length = max(float(np.linalg.norm(p1 - p0)), float(np.linalg.norm(w_rel)) * _ROTATION_RADIUS_M)
    period_s = 1.0 / control_rate_hz
    if length < _MIN_PATH_M:
        return SampledJointTrajectory(q0[None, :], period_s)

    profile = _path_profile(length, speed_mps, limits)
    profile_s = float(profile.duration)
    n_steps = max(1, math.ceil(profile_s / period_s - 1e-9))
    times_s = np.arange(n_steps + 1) * period_s
    u = np.array([profile.at_time(min(float(t), profile_s))[0][0] for t in times_s]) / length
    u[-1] = 1.0
    u = np.clip(u, 0.0, 1.0)
    max_speed = line_joint_speed_limit_radps(limits)
    max_step = min(limits.max_joint_step_rad, max_speed * period_s)
    names = kinematics.joint_names

    q_samples = np.empty((n_steps + 1, N_JOINTS))
    q_samples[0] = q0
    q_prev = q0
    for k in range(1, n_steps + 1):
        T_k = np.eye(4)
        T_k[:3, :3] = R0 @ pin.exp3(u[k] * w_rel)
        T_k[:3, 3] = (1.0 - u[k]) * p0 + u[k] * p1
        try:
            q_k = kinematics.ik(T_k, q_prev)
        except UnreachableError as err:
            raise UnreachableError(
                f"linear move {_fmt(p0)} -> {_fmt(p1)} m, at t = {times_s[k]:.3f} s: {err}"
            ) from None
        step = np.abs(q_k - q_prev)
        j = int(np.argmax(step))
        if step[j] > max_step:
            what = (
                f"jump of {step[j]:.3f} rad (limit {limits.max_joint_step_rad:.3f} rad per step)"
                if step[j] > limits.max_joint_step_rad
                else f"speed of {step[j] / period_s:.2f} rad/s (limit {max_speed:.2f} rad/s)"
            )
            raise TrajectoryError(
                f"linear move {_fmt(p0)} -> {_fmt(p1)} m: {names[j]} would need a {what} at "
                f"t = {times_s[k]:.3f} s, tool at {_fmt(T_k[:3, 3])} m (singularity or branch change)"
            )
        if not kinematics.within_limits(q_k):
            raise TrajectoryError(
                f"linear move {_fmt(p0)} -> {_fmt(p1)} m leaves the joint limits at t = {times_s[k]:.3f} s"
            )
        q_samples[k] = q_k
        q_prev = q_k
    return SampledJointTrajectory(q_samples, period_s)
