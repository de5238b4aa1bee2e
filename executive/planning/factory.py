"""Wire the two planners of the paper's comparison from one config and one motion generator."""

from __future__ import annotations

import numpy as np

from executive.config import RunConfig
from executive.geometry import Matrix4
from executive.motion.collision import ArmGeometry
from executive.motion.generator import MotionGenerator
from executive.planning.actions import Planner
from executive.planning.feasibility import ReachabilityCheck, TableClearance
from executive.planning.grasp import FingerClearance
from executive.planning.greedy import GreedyPlanner
from executive.planning.keyframes import KeyframeBuilder
from executive.planning.pick_only import PickOnlyPlanner
from executive.planning.predict import PushPredictor


def make_planners(config: RunConfig, T_table_base: Matrix4, motion: MotionGenerator) -> dict[str, Planner]:
    """``{"greedy": Push+Pick&Place, "pick-only": Pick&Place}``; grasp yaws follow FK of the home joints."""
    home = np.asarray(config.robot.home_joints_rad, dtype=np.float64)
    T_base_tool_home = motion.kinematics.fk(home)
    p_home = T_base_tool_home[:3, 3]
    keyframes = KeyframeBuilder(
        config,
        T_table_base,
        R_base_tool_home=T_base_tool_home[:3, :3],
        p_base_tool_home=(float(p_home[0]), float(p_home[1]), float(p_home[2])),
    )
    table = TableClearance(ArmGeometry(), T_table_base, config.table)
    feasibility = ReachabilityCheck(motion, home, config.robot.push_posture_joints_rad, table)
    clearance = FingerClearance(keyframes, config.object_spec.radius_m)
    return {
        "greedy": GreedyPlanner(keyframes, PushPredictor(config), feasibility, config, clearance=clearance),
        "pick-only": PickOnlyPlanner(keyframes, feasibility, config, clearance=clearance),
    }
