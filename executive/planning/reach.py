"""How far from the base the overhead grasp reaches: the arm's outer limit for picks and places.

The goal regions are sampled beside the object area without regard to the arm, so a goal can reach
past where an overhead pregrasp is solvable (seed 8 of the sweep: the far side of a goal 0.78 m out).
A place spot sampled there passes every geometric rule and fails only in the reachability check,
after it was chosen, and the last object of a colour is then given up although nearer spots were free.
Pushes meet the same limit from the other side: one that carries a neighbour past it, outside its
goal, strands it, since no push pulls an object back towards the base.

The base is level (the mounting is a translation and a yaw) and the overhead grasp's yaw follows the
bearing from the base (``KeyframeBuilder.default_yaws_table_rad``, the base joint does the turning), so
the limit is a radius, the same on every bearing: found once, on first use, by bisection with the same
keyframes and IK the reachability check uses (pregrasp, then the grasp below it).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import NDArray

from executive.geometry import Matrix4
from executive.motion.kinematics import UR5Kinematics
from executive.motion.trajectory import JointVector, TrajectoryError
from executive.planning.actions import PickPlaceKeyframes
from executive.planning.keyframes import KeyframeBuilder

log = logging.getLogger(__name__)

INNER_M = 0.30  # radii searched: from here (reachable in front of a UR5) ...
OUTER_M = 1.00  # ... to here (beyond the UR5's 0.85 m reach)
TOLERANCE_M = 0.002  # bisection stops when the bracket is this narrow; the limit is its inside


class OverheadReach:
    """The outer radius (from the base, in the table plane) of solvable overhead picks and places."""

    def __init__(
        self, keyframes: KeyframeBuilder, kinematics: UR5Kinematics,
        home_joints: JointVector | tuple[float, ...], T_table_base: Matrix4,
    ) -> None:
        self._keyframes = keyframes
        self._kinematics = kinematics
        self._home = np.asarray(home_joints, dtype=np.float64)
        self._T_table_base = np.asarray(T_table_base, dtype=np.float64)
        self._limit_m: float | None = None

    @property
    def limit_m(self) -> float:
        """The radius (inf if even OUTER_M is reachable; 0 if not even INNER_M is)."""
        if self._limit_m is None:
            self._limit_m = self._search()
            log.debug("overhead reach: %.3f m from the base", self._limit_m)
        return self._limit_m

    def spare_m(self, p_table: NDArray[np.float64]) -> NDArray[np.float64]:
        """How far inside the limit each of the (N, 2) table points lies; negative: beyond it."""
        offset = np.asarray(p_table, dtype=np.float64).reshape(-1, 2) - self._T_table_base[:2, 3]
        return np.asarray(self.limit_m - np.hypot(offset[:, 0], offset[:, 1]), dtype=np.float64)

    def within(self, p_table: NDArray[np.float64], margin_m: float = 0.0) -> NDArray[np.bool_]:
        """Which of the (N, 2) table points lie at least ``margin_m`` inside the limit."""
        return self.spare_m(p_table) >= margin_m

    def _search(self) -> float:
        """Bisection on the radius straight ahead of the base, each step seeded from the last
        reachable solution (a few cm away on the same branch, so restarts would only cost time)."""
        try:
            seed = self._kinematics.ik(self._pick_at(INNER_M).pregrasp.matrix(), self._home)
        except TrajectoryError:
            return 0.0
        if self._solve(OUTER_M, seed) is not None:
            return math.inf
        inside, outside = INNER_M, OUTER_M
        while outside - inside > TOLERANCE_M:
            middle = 0.5 * (inside + outside)
            q = self._solve(middle, seed)
            if q is None:
                outside = middle
            else:
                inside, seed = middle, q
        return inside

    def _solve(self, radius_m: float, seed: JointVector) -> JointVector | None:
        """Pregrasp joints at that radius (its grasp solved too), or None when either is out of reach."""
        keyframes = self._pick_at(radius_m)
        try:
            q = self._kinematics.ik(keyframes.pregrasp.matrix(), seed, restarts=False)
            self._kinematics.ik(keyframes.grasp.matrix(), q, restarts=False)
        except TrajectoryError:
            return None
        return q

    def _pick_at(self, radius_m: float) -> PickPlaceKeyframes:
        """The planner's own overhead pick keyframes ``radius_m`` along the base's x axis."""
        p_table = self._T_table_base @ np.array([radius_m, 0.0, 0.0, 1.0])
        xy = (float(p_table[0]), float(p_table[1]))
        return self._keyframes.pick_place(0, xy, xy).keyframes
