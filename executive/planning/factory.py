"""Wire the two planners of the paper's comparison from one config and one motion generator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from executive.config import RunConfig
from executive.geometry import Matrix4
from executive.motion.collision import ArmGeometry
from executive.motion.generator import MotionGenerator
from executive.motion.kinematics import UR5Kinematics
from executive.motion.self_collision import SelfCollision
from executive.planning.actions import Planner
from executive.planning.durations import ActionTimer
from executive.planning.feasibility import ReachabilityCheck, TableClearance
from executive.planning.footprint import ArmFootprint
from executive.planning.grasp import FingerClearance
from executive.planning.greedy import GreedyPlanner
from executive.planning.keyframes import KeyframeBuilder
from executive.planning.lookahead import LookaheadPlanner
from executive.planning.pick_only import PickOnlyPlanner
from executive.planning.predict import PushPredictor
from executive.planning.push_lines import PushLines
from executive.planning.push_model import PushModelParams, load_params
from executive.planning.reach import OverheadReach
from executive.planning.sweep import ArmSweeps


def make_keyframes(config: RunConfig, T_table_base: Matrix4, kinematics: UR5Kinematics) -> KeyframeBuilder:
    """Keyframes whose grasp yaws follow FK of the configured home joints."""
    T_base_tool_home = kinematics.fk(np.asarray(config.robot.home_joints_rad, dtype=np.float64))
    p_home = T_base_tool_home[:3, 3]
    return KeyframeBuilder(
        config,
        T_table_base,
        R_base_tool_home=T_base_tool_home[:3, :3],
        p_base_tool_home=(float(p_home[0]), float(p_home[1]), float(p_home[2])),
    )


@dataclass(frozen=True)
class PushModel:
    """The arm-derived push machinery one planner uses: sweeps, line search and predictor."""

    sweeps: ArmSweeps
    lines: PushLines
    predictor: PushPredictor


def make_push_model(
    config: RunConfig,
    T_table_base: Matrix4,
    kinematics: UR5Kinematics,
    keyframes: KeyframeBuilder,
    params: PushModelParams | None = None,
    geometry: ArmGeometry | None = None,
) -> PushModel:
    """Footprint in the objects' height band; parameters from ``prediction.model_path`` by default."""
    footprint = ArmFootprint(geometry or ArmGeometry(), T_table_base, config.object_spec.height_m)
    sweeps = ArmSweeps(kinematics, footprint, config.robot.push_posture_joints_rad)
    if params is None:
        params = load_params(config.prediction.model_path)
    return PushModel(sweeps, PushLines(config, keyframes, sweeps), PushPredictor(config, sweeps, params))


def make_planners(
    config: RunConfig,
    T_table_base: Matrix4,
    motion: MotionGenerator,
    push_params: PushModelParams | None = None,
) -> dict[str, Planner]:
    """``{"greedy": the paper's Push+Pick&Place, "lookahead": the time-aware one, "pick-only": Pick&Place}``.

    The lookahead planner shares the greedy one's candidates and predictor (and so its caches)."""
    home = np.asarray(config.robot.home_joints_rad, dtype=np.float64)
    keyframes = make_keyframes(config, T_table_base, motion.kinematics)
    geometry = ArmGeometry()
    table = TableClearance(geometry, T_table_base, config.table)
    feasibility = ReachabilityCheck(
        motion, home, config.robot.push_posture_joints_rad, table, SelfCollision(),
        push_rest_joints=config.robot.push_rest_joints_rad,
    )
    clearance = FingerClearance(keyframes, config.object_spec.radius_m)
    push = make_push_model(config, T_table_base, motion.kinematics, keyframes, push_params, geometry)
    reach = OverheadReach(keyframes, motion.kinematics, home, T_table_base)
    greedy = GreedyPlanner(keyframes, push.predictor, feasibility, config, push.lines, clearance=clearance,
                           reach=reach)
    return {
        "greedy": greedy,
        "lookahead": LookaheadPlanner(greedy, ActionTimer(motion, config, feasibility), config),
        "pick-only": PickOnlyPlanner(keyframes, feasibility, config, clearance=clearance, reach=reach),
    }
