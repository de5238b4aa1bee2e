"""UR5 forward and inverse kinematics on the example-robot-data URDF, with pinocchio.

The IK is numerical (damped least squares on the SE3 log error) rather than the closed-form UR
solution so that it works on the URDF as shipped, whatever the link offsets. Callers plan in
joint-space branches (elbow up, wrist down, ...): a solution that silently flips branch would make the
arm sweep through the workspace, so ``ik`` only returns solutions on the seed's branch, nearest the seed.
"""

from __future__ import annotations

import importlib.metadata
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from executive.geometry import Matrix4
from executive.motion.trajectory import JointVector, TrajectoryError

_URDF_SUFFIX = ("robots", "ur_description", "urdf", "ur5_robot.urdf")
_PACKAGE_NAME = "example-robot-data"

POSITION_TOLERANCE_M = 1e-4
ORIENTATION_TOLERANCE_RAD = 1e-3
# Newton converges quadratically once close: iterate well past the acceptance tolerance, it is cheap.
_CONVERGED_POSITION_M = 1e-8
_CONVERGED_ORIENTATION_RAD = 1e-7
_MAX_ITERATIONS = 60
_MAX_STEP_RAD = 0.5
# Signed quantities that change sign only through a singularity; below this they count as "either".
_BRANCH_DEADBAND = 1e-3
_DAMPING = 1e-6
# Far from the solution, damp more: the linearisation is poor and a full Gauss-Newton step overshoots.
_DAMPING_PER_ERROR2 = 1e-3
_EYE6 = np.eye(6)
_CONTINUATION_STEPS = 8
_RESTART_OFFSETS_RAD = tuple(
    s * np.array(v, dtype=np.float64)
    for s in (0.1, 0.3)
    for v in ((1, -1, 1, -1, 1, -1), (-1, 1, -1, 1, -1, 1), (0, 1, -1, 0, 1, 0))
)
_GLOBAL_STARTS = 32


def _halton(index: int, base: int) -> float:
    """Low-discrepancy point in [0, 1): deterministic, evenly spread restarts without any RNG."""
    result, f = 0.0, 1.0
    while index > 0:
        f /= base
        result += f * (index % base)
        index //= base
    return result


def _global_start(i: int) -> JointVector:
    """The i-th restart, spread over the joint space; shoulder lift in [-pi, 0] (upper arm up)."""
    h = [_halton(i, base) for base in (2, 3, 5, 7, 11, 13)]
    return np.array([
        math.pi * (2 * h[0] - 1), -math.pi * h[1], math.pi * h[2],
        math.pi * (2 * h[3] - 1), math.pi * h[4], math.pi * (2 * h[5] - 1),
    ])


_GLOBAL_STARTS_RAD = tuple(_global_start(i) for i in range(1, _GLOBAL_STARTS + 1))


class UnreachableError(TrajectoryError):
    """No joint solution for a tool pose: out of reach, past a joint limit, or only on another branch."""


def ur5_urdf_path() -> Path:
    """The ur5_robot.urdf installed by the example-robot-data wheel (under its cmeel prefix)."""
    try:
        dist = importlib.metadata.distribution(_PACKAGE_NAME)
    except importlib.metadata.PackageNotFoundError:
        raise FileNotFoundError(f"the {_PACKAGE_NAME} package is not installed") from None
    for file in dist.files or ():
        if tuple(file.parts[-len(_URDF_SUFFIX):]) == _URDF_SUFFIX:
            path = Path(str(dist.locate_file(file)))
            if path.is_file():
                return path
    raise FileNotFoundError(f"{_PACKAGE_NAME} is installed but ships no {'/'.join(_URDF_SUFFIX)}")


def ur5_mesh_search_dir() -> Path:
    """Directory that ``package://example-robot-data/...`` URIs in the URDF resolve against."""
    # .../share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf -> .../share
    return ur5_urdf_path().parents[len(_URDF_SUFFIX)]


def _wrap_to_pi(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray((a + np.pi) % (2.0 * np.pi) - np.pi, dtype=np.float64)


class UR5Kinematics:
    """Kinematics of the six UR5 joints in URDF order; poses are ``T_base_<frame>`` in ``base_link``."""

    def __init__(self, urdf_path: Path | None = None, tool_frame: str = "tool0") -> None:
        path = urdf_path if urdf_path is not None else ur5_urdf_path()
        self._model = pin.buildModelFromUrdf(str(path))
        if self._model.nq != 6:
            raise ValueError(f"{path}: expected 6 joints, the model has {self._model.nq}")
        self._data = self._model.createData()
        self.tool_frame = tool_frame
        self._tool_id = self._frame_id(tool_frame)
        self._shoulder_id = self._frame_id("shoulder_link")
        self._wrist_id = self._frame_id("wrist_3_link")
        self.joint_names: tuple[str, ...] = tuple(str(n) for n in self._model.names[1:])
        self.lower_limits_rad: JointVector = np.array(self._model.lowerPositionLimit, dtype=np.float64)
        self.upper_limits_rad: JointVector = np.array(self._model.upperPositionLimit, dtype=np.float64)

    def _frame_id(self, name: str) -> int:
        if not self._model.existFrame(name):
            known = ", ".join(f.name for f in self._model.frames)
            raise KeyError(f"no frame {name!r} in the UR5 model (frames: {known})")
        return int(self._model.getFrameId(name))

    def _q(self, q: JointVector | tuple[float, ...]) -> JointVector:
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
        if arr.shape != (6,):
            raise ValueError(f"expected 6 joint values, got {arr.shape[0]}")
        return arr

    def fk(self, q: JointVector | tuple[float, ...]) -> Matrix4:
        """T_base_tool for joint positions ``q``."""
        pin.forwardKinematics(self._model, self._data, self._q(q))
        return np.array(pin.updateFramePlacement(self._model, self._data, self._tool_id).homogeneous)

    def frame_pose(self, q: JointVector | tuple[float, ...], frame_name: str) -> Matrix4:
        """T_base_<frame_name> for any frame of the URDF (links and joints)."""
        fid = self._frame_id(frame_name)
        pin.forwardKinematics(self._model, self._data, self._q(q))
        return np.array(pin.updateFramePlacement(self._model, self._data, fid).homogeneous)

    def within_limits(self, q: JointVector) -> bool:
        return bool(np.all(q >= self.lower_limits_rad) and np.all(q <= self.upper_limits_rad))

    def branch(self, q: JointVector | tuple[float, ...]) -> tuple[int, int, int]:
        """(shoulder, elbow, wrist) signs; 0 means at (or within a hair of) the singularity.

        These are the three binary choices of the closed-form UR IK: the wrist in front of or behind
        the shoulder, sin(elbow), sin(wrist_2). Each changes sign only through a singularity.
        """
        qa = self._q(q)
        pin.forwardKinematics(self._model, self._data, qa)
        shoulder = pin.updateFramePlacement(self._model, self._data, self._shoulder_id)
        wrist = pin.updateFramePlacement(self._model, self._data, self._wrist_id)
        reach = float(shoulder.actInv(wrist.translation)[0])

        def sign(v: float) -> int:
            return 0 if abs(v) < _BRANCH_DEADBAND else (1 if v > 0 else -1)

        return (sign(reach), sign(math.sin(qa[2])), sign(math.sin(qa[4])))

    def same_branch(self, q_a: JointVector, q_b: JointVector) -> bool:
        pairs = zip(self.branch(q_a), self.branch(q_b), strict=True)
        return all(a == b or a == 0 or b == 0 for a, b in pairs)

    def ik(
        self, T_base_tool: Matrix4, q_seed: JointVector | tuple[float, ...], restarts: bool = True
    ) -> JointVector:
        """Joint positions reaching ``T_base_tool`` on the seed's branch, nearest the seed.

        Tries the seed itself, then a continuation from the seed's own pose towards the target (which
        stays on the branch when the target is far), then (with ``restarts``) a few fixed perturbations
        of the seed, then fixed starts spread over the joint space. Only failures pay for the restarts
        (~40-130 ms); searches that solve from a nearby same-branch seed and can afford a rare false
        "unreachable" turn them off.
        """
        seed = self._q(q_seed)
        target = pin.SE3(np.asarray(T_base_tool, dtype=np.float64))
        best = (math.inf, math.inf)
        off_branch = False
        for q, err in self._attempts(target, seed, restarts):
            if err[0] + err[1] < best[0] + best[1]:
                best = err
            if err[0] > POSITION_TOLERANCE_M or err[1] > ORIENTATION_TOLERANCE_RAD:
                continue
            q = self._nearest_equivalent(q, seed)
            if self.same_branch(q, seed):
                return q
            off_branch = True
        p = target.translation
        rpy = pin.rpy.matrixToRpy(target.rotation)
        if off_branch:
            branch = self.branch(seed)
            detail = f"solutions exist only off the seed's (shoulder, elbow, wrist) branch {branch}"
        else:
            detail = f"closest approach {best[0]:.3g} m / {best[1]:.3g} rad"
        raise UnreachableError(
            f"tool pose p_base=({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m "
            f"rpy=({rpy[0]:.3f}, {rpy[1]:.3f}, {rpy[2]:.3f}) rad is unreachable from seed "
            f"{np.array2string(seed, precision=3)}: {detail}"
        )

    def _attempts(
        self, target: pin.SE3, seed: JointVector, restarts: bool = True
    ) -> Iterator[tuple[JointVector, tuple[float, float]]]:
        """Candidate solutions, lazily: almost every solve succeeds on the first."""
        yield self._solve(target, seed)
        # Continuation: walk the target in from the seed's own pose, warm-starting each step.
        start = self._placement(seed)
        q = seed
        for k in range(1, _CONTINUATION_STEPS + 1):
            q, _ = self._solve(_interpolate(start, target, k / _CONTINUATION_STEPS), q)
        yield self._solve(target, q)
        if not restarts:
            return
        for offset in _RESTART_OFFSETS_RAD:
            yield self._solve(target, seed + offset)
        # Last resort for far seeds: starts all over the joint space, with the seed's elbow and wrist.
        sign_elbow = -1.0 if math.sin(seed[2]) < 0 else 1.0
        sign_wrist = -1.0 if math.sin(seed[4]) < 0 else 1.0
        for start in _GLOBAL_STARTS_RAD:
            q = start.copy()
            q[2] *= sign_elbow
            q[4] *= sign_wrist
            yield self._solve(target, q)

    def _nearest_equivalent(self, q: JointVector, seed: JointVector) -> JointVector:
        """Shift each joint by whole turns to within pi of the seed, where the limits allow it."""
        shifted = seed + _wrap_to_pi(q - seed)
        inside = (shifted >= self.lower_limits_rad) & (shifted <= self.upper_limits_rad)
        return np.where(inside, shifted, q)

    def _placement(self, q: JointVector) -> pin.SE3:
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, self._tool_id)

    def _solve(self, target: pin.SE3, q0: JointVector) -> tuple[JointVector, tuple[float, float]]:
        """Levenberg-Marquardt on log6(T_tool^-1 T_target), clamped to the joint limits.

        Returns the last iterate and its (position m, orientation rad) error.
        """
        model, data, fid = self._model, self._data, self._tool_id
        lower, upper = self.lower_limits_rad, self.upper_limits_rad
        q = np.clip(q0, lower, upper)
        for _ in range(_MAX_ITERATIONS):
            pin.computeJointJacobians(model, data, q)  # also the forward kinematics
            M = pin.updateFramePlacement(model, data, fid)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
            iMd = M.actInv(target)
            err = pin.log6(iMd).vector
            pos_err = float(np.linalg.norm(M.translation - target.translation))
            rot_err = float(np.linalg.norm(err[3:]))
            if pos_err < _CONVERGED_POSITION_M and rot_err < _CONVERGED_ORIENTATION_RAD:
                return q, (pos_err, rot_err)
            Je = pin.Jlog6(iMd) @ J
            damping = _DAMPING + _DAMPING_PER_ERROR2 * float(err @ err)
            dq = Je.T @ np.linalg.solve(Je @ Je.T + damping * _EYE6, err)
            step = float(np.max(np.abs(dq)))
            if step > _MAX_STEP_RAD:
                dq *= _MAX_STEP_RAD / step
            q = np.clip(q + dq, lower, upper)
        M = self._placement(q)
        pos_err = float(np.linalg.norm(M.translation - target.translation))
        rot_err = float(np.linalg.norm(pin.log3(M.rotation.T @ target.rotation)))
        return q, (pos_err, rot_err)


def _interpolate(a: pin.SE3, b: pin.SE3, u: float) -> pin.SE3:
    """Straight line in position, slerp in orientation (not the screw motion of SE3 interpolation)."""
    R = a.rotation @ pin.exp3(u * pin.log3(a.rotation.T @ b.rotation))
    return pin.SE3(R, (1.0 - u) * a.translation + u * b.translation)
