"""What a driver executes: a time-parameterised joint path that knows its own duration.

Drivers sample a trajectory at their own control rate; they never plan. Both implementations are
immutable, so a trajectory can be logged, inspected and executed twice with the same result.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

JointVector = NDArray[np.float64]


@runtime_checkable
class JointTrajectory(Protocol):
    """A joint-space trajectory for the six UR5 joints, starting at t = 0."""

    @property
    def duration_s(self) -> float: ...

    @property
    def q_start(self) -> JointVector: ...

    @property
    def q_end(self) -> JointVector: ...

    def sample(self, t_s: float) -> tuple[JointVector, JointVector]:
        """Joint positions (rad) and velocities (rad/s) at ``t_s``, clamped to [0, duration_s]."""
        ...


class TrajectoryError(RuntimeError):
    """No trajectory could be made: unreachable keyframe, joint jump, limit violated."""
