"""The arm's footprint along a planned push: what the predictor moves through the objects.

The push line is solved the way the robot will run it: IK of the approach from the push posture seed,
then the descent, then points along the line, each seeded from the previous one (the 125 Hz Cartesian
generator does the same at every step). At every sample the footprint is cut from the links' collision
geometry (:mod:`executive.planning.footprint`); tool0 moves in a straight line with a fixed orientation,
so the gripper's cut only translates while the forearm's changes shape with the elbow and base joints.
Sweeps are data (frozen) and cached per line, since unmoved objects keep their push lines between
decisions.
"""

from __future__ import annotations

import bisect
import functools
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from executive.motion.kinematics import UR5Kinematics
from executive.motion.trajectory import JointVector, TrajectoryError
from executive.planning.actions import PushAction
from executive.planning.footprint import ArmFootprint, LinkFootprint

# Only wrist_1 and the forearm change shape along a line, slowly: 8 cm samples predicted 120 logged
# pushes with the same errors as 4 cm (p90 3.20 vs 3.29 cm) in 0.7 of the time.
SWEEP_SAMPLE_SPACING_M = 0.08
# Between samples of a straight line the joints move smoothly; more than this per metre of line means
# the IK switched solutions (0.5 rad between 2 cm samples), which the 125 Hz line would refuse too.
MAX_JOINT_RATE_RAD_PER_M = 25.0
MAX_SAMPLE_JUMP_RAD = 1.0  # and never more than this between samples (the feasibility check's limit)
CACHE_SIZE = 512
SEED_CELL_M = 0.10
SEED_CELL_RAD = math.radians(30.0)
CACHE_RESOLUTION_M = 1e-4


@dataclass(frozen=True, eq=False)
class SweepSample:
    """The footprint with tool0 at ``p_table_tool`` (xy), ``s_m`` along the line from its start."""

    s_m: float
    p_table_tool: tuple[float, float]
    q_rad: JointVector | None
    footprints: tuple[LinkFootprint, ...]


@dataclass(frozen=True, eq=False)
class PushSweep:
    """Samples from the push start (s = 0) to its end (s = length), in order."""

    samples: tuple[SweepSample, ...]
    length_m: float

    def at(self, s_m: float) -> SweepSample:
        """The last sample at or before ``s_m`` (the first one before the line starts)."""
        index = bisect.bisect_right(self.s_values_m, s_m + 1e-12) - 1
        return self.samples[max(index, 0)]

    @functools.cached_property
    def s_values_m(self) -> tuple[float, ...]:
        return tuple(sample.s_m for sample in self.samples)


class SweepSource(Protocol):
    def sweep(self, action: PushAction) -> PushSweep: ...


def _line_points(action: PushAction, spacing_m: float) -> list[tuple[float, np.ndarray]]:
    start = np.asarray(action.p_table_start, dtype=np.float64)
    end = np.asarray(action.p_table_end, dtype=np.float64)
    length_m = float(np.linalg.norm(end - start))
    count = max(1, math.ceil(length_m / spacing_m))
    return [(length_m * i / count, start + (end - start) * (i / count)) for i in range(count + 1)]


class ArmSweeps:
    """Footprints of the real arm along a push, from IK along its line (see the module docstring)."""

    def __init__(
        self,
        kinematics: UR5Kinematics,
        footprint: ArmFootprint,
        push_seed_joints: JointVector | tuple[float, ...],
        spacing_m: float = SWEEP_SAMPLE_SPACING_M,
    ) -> None:
        self._kinematics = kinematics
        self.footprint = footprint
        self._seed = np.asarray(push_seed_joints, dtype=np.float64)
        self._spacing_m = spacing_m
        self._cache: OrderedDict[tuple[int, ...], PushSweep] = OrderedDict()
        self._seeds: dict[tuple[int, int, int], JointVector] = {}

    def start_joints(self, action: PushAction, near: JointVector | None = None) -> JointVector:
        """Joints at the push start on the push posture's branch (as the robot reaches it: approach from
        the push posture, then down).

        On one branch the UR5's solution is unique up to whole turns, so any same-branch seed gives the
        same arm geometry: the solve starts from ``near`` (a search stepping along a line) or from the
        solution of an earlier push nearby, and only falls back to the full chain from the push posture.
        The executed chain itself is checked by the feasibility check, not here.
        """
        T_start = action.keyframes.push_start.matrix()
        cell = self._cell(T_start)
        seed = near if near is not None else self._seeds.get(cell)
        if seed is not None:
            try:
                q: JointVector | None = self._kinematics.ik(T_start, seed, restarts=False)
            except TrajectoryError:
                q = None
            if q is not None and self._kinematics.same_branch(q, self._seed):
                self._seeds[cell] = q
                return q
        q_approach = self._kinematics.ik(action.keyframes.approach.matrix(), self._seed, restarts=False)
        q_start = self._kinematics.ik(T_start, q_approach, restarts=False)
        self._seeds[cell] = q_start
        return q_start

    @staticmethod
    def _cell(T_base_tool: NDArray[np.float64]) -> tuple[int, int, int]:
        """Warm-start cell: 10 cm of tool position, 30 degrees of tool z heading."""
        x, y = float(T_base_tool[0, 3]), float(T_base_tool[1, 3])
        heading = math.atan2(float(T_base_tool[1, 2]), float(T_base_tool[0, 2]))
        return (round(x / SEED_CELL_M), round(y / SEED_CELL_M), round(heading / SEED_CELL_RAD))

    def sweep(self, action: PushAction) -> PushSweep:
        """Raises TrajectoryError (UnreachableError) when the line cannot be followed on one branch."""
        key = self._key(action)
        cached = self._cache.get(key)
        if cached is not None:
            self._cache.move_to_end(key)
            return cached
        result = self._solve(action)
        self._cache[key] = result
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return result

    def _key(self, action: PushAction) -> tuple[int, ...]:
        values = (*action.p_table_start, *action.p_table_end, *action.keyframes.push_start.p_base_tool)
        return tuple(round(v / CACHE_RESOLUTION_M) for v in values)

    def _solve(self, action: PushAction) -> PushSweep:
        start, end = action.keyframes.push_start, action.keyframes.push_end
        R = start.matrix()[:3, :3]
        p_start = np.asarray(start.p_base_tool, dtype=np.float64)
        p_end = np.asarray(end.p_base_tool, dtype=np.float64)
        q = self.start_joints(action)
        points = _line_points(action, self._spacing_m)
        length_m = points[-1][0]
        qs = []
        for s_m, _ in points:
            fraction = s_m / length_m if length_m > 0 else 0.0
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = p_start + fraction * (p_end - p_start)
            q_next = self._kinematics.ik(T, q, restarts=False)
            jump = float(np.max(np.abs(q_next - q)))
            if jump > min(MAX_JOINT_RATE_RAD_PER_M * self._spacing_m, MAX_SAMPLE_JUMP_RAD):
                raise TrajectoryError(f"push line: joint jump of {jump:.2f} rad at {s_m:.3f} m along")
            q = q_next
            qs.append(q.copy())
        samples = tuple(
            SweepSample(s_m, (float(p[0]), float(p[1])), q_sample, cut)
            for (s_m, p), q_sample, cut in zip(points, qs, self.footprint.along(qs), strict=True)
        )
        return PushSweep(samples, length_m)


@dataclass(frozen=True)
class BarSweeps:
    """The reference planner's fixed rectangle (0.32 m x 0.08 m Box2D pusher), for comparison only.

    The bar's long side is perpendicular to the push, centred ``centre_ahead_m`` out along the tool's
    pointing direction (away from the base) from tool0.
    """

    length_m: float = 0.32
    width_m: float = 0.08
    centre_out_m: float = 0.08
    p_table_base_xy: tuple[float, float] = (0.0, 0.0)

    def sweep(self, action: PushAction) -> PushSweep:
        start = np.asarray(action.p_table_start, dtype=np.float64)
        end = np.asarray(action.p_table_end, dtype=np.float64)
        d = (end - start) / max(float(np.linalg.norm(end - start)), 1e-12)
        n = np.array([-d[1], d[0]])
        if float(n @ (0.5 * (start + end) - np.asarray(self.p_table_base_xy))) < 0.0:
            n = -n
        samples = []
        for s_m, p in _line_points(action, 1e9):
            c = p + self.centre_out_m * n
            hw, hl = self.width_m / 2.0, self.length_m / 2.0
            corners = np.array(
                [c - hw * d - hl * n, c + hw * d - hl * n, c + hw * d + hl * n, c - hw * d + hl * n]
            )
            e1, e2 = corners[1] - corners[0], corners[2] - corners[1]
            if float(e1[0] * e2[1] - e1[1] * e2[0]) < 0:
                corners = corners[::-1].copy()
            xy = (float(p[0]), float(p[1]))
            samples.append(SweepSample(s_m, xy, None, (LinkFootprint("bar", corners),)))
        return PushSweep(tuple(samples), float(np.linalg.norm(end - start)))
