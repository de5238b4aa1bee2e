"""How well PushPredictor foresees a real push: random pushes run in PyBullet and in pymunk from one start.

Each push is sampled as the greedy planner would make it (``greedy.push_line`` for one object toward its
goal), with the other objects scattered in and beside the swept area. It is executed the way the tree
executes it (approach above the start seeded from the push posture, descend, the line at the push
speed, retract; each phase built from the measured joints, the driver advanced in tick periods) and
predicted from the same start. Prints figures, asserts nothing.

Usage: python benchmarks/push_fidelity.py [--pushes 200] [--seed 0] [--jobs 2] [--json PATH]
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from executive.behaviours.motion import TIMEOUT_FACTOR, TIMEOUT_MARGIN_S, StepChain, TrajectoryStep
from executive.config import Area, RunConfig, config_from_dict
from executive.drivers.protocol import DriverError, MotionState
from executive.drivers.pybullet_driver import PyBulletDriver
from executive.motion.generator import MotionGenerator
from executive.motion.kinematics import UR5Kinematics
from executive.motion.trajectory import TrajectoryError
from executive.planning.actions import PushAction
from executive.planning.feasibility import ReachabilityCheck
from executive.planning.greedy import EDGE_SAFETY_M, push_line
from executive.planning.greedy import MOVED_M as GREEDY_MOVED_M
from executive.planning.keyframes import KeyframeBuilder
from executive.planning.predict import PushPredictor, objects_off_table
from executive.scenario import Scene, T_table_base, generate_scene
from executive.world import Colour, GoalRegion, ObjectState, WorldState

MOVED_M = 0.01  # an object moved if reality or prediction displaced it by more than this
MAX_IN_SWEPT = 6
NEAR_BAND_M = 0.08  # "near" objects lie this far beyond the swept area's sides, where the real arm may reach
MAX_NEAR = 2
TIPPED_RAD = 0.2  # a cylinder resting at more than this from vertical leans on something or lies down
SETTLE_TICK_MOVE_M = 1e-4  # after the retract, wait until no object moves more than this per tick
SETTLE_MAX_S = 1.0
MAX_CASE_ATTEMPTS = 1000
MAX_PLACEMENT_ATTEMPTS = 200

Point = tuple[float, float]


@dataclass(frozen=True)
class PushCase:
    """One benchmark push: the explicit scene, the pushed object and its push line (table frame)."""

    index: int
    config: RunConfig
    scene: Scene
    object_id: int
    line: tuple[Point, Point]
    swept_ids: tuple[int, ...]


@functools.cache
def _kinematics() -> UR5Kinematics:
    """One pinocchio model per process (workers build theirs on first use)."""
    return UR5Kinematics()


def _motion(config: RunConfig) -> MotionGenerator:
    return MotionGenerator(_kinematics(), config.robot.limits, config.robot.control_rate_hz)


def _keyframes(config: RunConfig) -> KeyframeBuilder:
    """As ``planning.factory`` builds them: grasp yaws from FK of the home joints (unused by pushes)."""
    T_home = _kinematics().fk(np.asarray(config.robot.home_joints_rad, dtype=np.float64))
    p = T_home[:3, 3]
    return KeyframeBuilder(
        config, T_table_base(config.mounting), T_home[:3, :3], (float(p[0]), float(p[1]), float(p[2]))
    )


# --- sampling ---------------------------------------------------------------------------------------


def _line_frame(line: tuple[Point, Point]) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    start, end = np.asarray(line[0]), np.asarray(line[1])
    length_m = float(np.linalg.norm(end - start))
    d = (end - start) / length_m
    return start, d, length_m


def swept_ids(world: WorldState, line: tuple[Point, Point], config: RunConfig,
              keyframes: KeyframeBuilder) -> tuple[int, ...]:
    """Objects the predictor's bar overlaps somewhere on its way from the line's start to its end."""
    start, d, length_m = _line_frame(line)
    n = np.array([-d[1], d[0]])
    r = config.object_spec.radius_m
    half_w, half_l = keyframes.pusher.width_m / 2.0, keyframes.pusher.length_m / 2.0
    out = []
    for o in world.objects:
        rel = np.asarray(o.p_table_object) - start
        s, u = float(rel @ d), float(rel @ n)
        if -half_w - r < s < length_m + half_w + r and abs(u) < half_l + r:
            out.append(o.object_id)
    return tuple(out)


def _inside(area: Area, p: Point) -> bool:
    x_min, x_max, y_min, y_max = area.bounds()
    return x_min <= p[0] <= x_max and y_min <= p[1] <= y_max


def _uniform(area: Area, rng: np.random.Generator) -> Point:
    x_min, x_max, y_min, y_max = area.bounds()
    return (float(rng.uniform(x_min, x_max)), float(rng.uniform(y_min, y_max)))


def _colour(rng: np.random.Generator) -> Colour:
    return Colour.RED if rng.integers(2) == 0 else Colour.BLUE


def _goals(defaults: RunConfig, rng: np.random.Generator) -> tuple[GoalRegion, GoalRegion]:
    sc = defaults.scenario
    for _ in range(MAX_PLACEMENT_ATTEMPTS):
        red, blue = _uniform(sc.goal_area, rng), _uniform(sc.goal_area, rng)
        if math.dist(red, blue) >= 2 * sc.goal_radius_m:
            radius_m = sc.goal_radius_m
            return GoalRegion(Colour.RED, red, radius_m), GoalRegion(Colour.BLUE, blue, radius_m)
    raise RuntimeError("scenario.goal_area too small for two goals")


def _place_near_line(
    objects: list[ObjectState], line: tuple[Point, Point], lateral_m: tuple[float, float],
    defaults: RunConfig, keyframes: KeyframeBuilder, rng: np.random.Generator,
) -> bool:
    """Append an object at |lateral offset| in ``lateral_m``, anywhere along the sweep; False if none fits."""
    start, d, length_m = _line_frame(line)
    n = np.array([-d[1], d[0]])
    sc = defaults.scenario
    reach_m = length_m + keyframes.pusher.width_m / 2.0 + defaults.object_spec.radius_m
    for _ in range(MAX_PLACEMENT_ATTEMPTS):
        s = float(rng.uniform(0.0, reach_m))
        u = float(rng.uniform(*lateral_m)) * (1.0 if rng.integers(2) == 0 else -1.0)
        xy = start + s * d + u * n
        p = (float(xy[0]), float(xy[1]))
        if _inside(sc.object_area, p) and all(
            math.dist(p, o.p_table_object) >= sc.min_separation_m for o in objects
        ):
            objects.append(ObjectState(len(objects), _colour(rng), p))
            return True
    return False


def sample_case(index: int, defaults: RunConfig, keyframes: KeyframeBuilder,
                rng: np.random.Generator) -> PushCase:
    """A random push with 1-6 objects in its swept area and 0-2 just beside it, all in the object area.

    The line is computed again once every object is down, so its start backs off from objects behind
    the pushed one exactly as the planner's would.
    """
    sc = defaults.scenario
    half_l = keyframes.pusher.length_m / 2.0
    r = defaults.object_spec.radius_m
    for _ in range(MAX_CASE_ATTEMPTS):
        goals = _goals(defaults, rng)
        n_swept = int(rng.integers(1, MAX_IN_SWEPT + 1))
        n_near = int(rng.integers(0, MAX_NEAR + 1))
        objects = [ObjectState(0, _colour(rng), _uniform(sc.object_area, rng))]
        first = push_line(WorldState(tuple(objects), goals), 0, defaults, keyframes)
        if first is None:
            continue
        bands = [(0.0, half_l + r)] * (n_swept - 1) + [(half_l + r, half_l + r + NEAR_BAND_M)] * n_near
        if not all(_place_near_line(objects, first, band, defaults, keyframes, rng) for band in bands):
            continue
        world = WorldState(tuple(objects), goals)
        line = push_line(world, 0, defaults, keyframes)
        if line is None:
            continue
        swept = swept_ids(world, line, defaults, keyframes)
        if not 1 <= len(swept) <= MAX_IN_SWEPT:
            continue
        config = config_from_dict({"scenario": {
            "objects": [{"colour": o.colour.value, "xy_m": o.p_table_object} for o in objects],
            "goals": [{"colour": g.colour.value, "xy_m": g.p_table_centre} for g in goals],
        }})
        scene = generate_scene(config.scenario, rng)  # explicit scene: validated, draws nothing
        return PushCase(index, config, scene, 0, line, swept)
    raise RuntimeError(f"no push case found in {MAX_CASE_ATTEMPTS} attempts")


# --- execution --------------------------------------------------------------------------------------


def _run_step(driver: PyBulletDriver, step: TrajectoryStep, tick_s: float) -> str | None:
    """Run one trajectory to its end as a motion behaviour would; the error, or None on success."""
    driver.start_trajectory(step.trajectory, kind=step.label)
    started_s = driver.now_s()
    limit_s = step.duration_s * TIMEOUT_FACTOR + TIMEOUT_MARGIN_S
    for _ in range(math.ceil(limit_s / tick_s) + 1):
        driver.advance(tick_s)
        status = driver.motion_status()
        if status.state is MotionState.SUCCEEDED:
            return None
        if status.state in (MotionState.FAILED, MotionState.CANCELLED):
            return status.error or status.state.value
        if driver.now_s() - started_s > limit_s:
            break
    driver.cancel()
    return f"{step.label}: timeout after {limit_s:.2f} s"


def _phases(chain: StepChain, action: PushAction, config: RunConfig, phase: str) -> None:
    """The steps of the tree's Approach, Push or Retract behaviour (executive/behaviours/motion.py)."""
    k = action.keyframes
    if phase == "approach":
        chain.pose("approach", k.approach.matrix(), q_seed_rad=np.array(config.robot.push_posture_joints_rad))
        chain.linear("descend", k.push_start.matrix())
    elif phase == "push":
        chain.linear("push", k.push_end.matrix(), speed_mps=action.speed_mps)
    else:
        chain.linear("retract", k.retract.matrix())


PHASES = ("approach", "push", "retract")


def _execute(
    driver: PyBulletDriver, action: PushAction, config: RunConfig, after_phase: dict[str, list[Point]]
) -> str | None:
    """Run the three phases, filling ``after_phase`` with the objects' positions after each; the error."""
    motion = _motion(config)
    for phase in PHASES:
        chain = StepChain(motion, driver.joint_positions(), config.robot.gripper.actuation_time_s)
        try:
            _phases(chain, action, config, phase)
        except TrajectoryError as err:
            return f"{phase} infeasible from the measured joints: {err}"
        for step in chain.steps:
            assert isinstance(step, TrajectoryStep)
            error = _run_step(driver, step, config.tick_period_s)
            if error is not None:
                return error
        after_phase[phase] = [o.p_table_object for o in driver.true_objects()]
    # Let whatever the arm set in motion come to rest (bounded), as the next perception would see it.
    before = driver.true_objects()
    for _ in range(math.ceil(SETTLE_MAX_S / config.tick_period_s)):
        driver.advance(config.tick_period_s)
        after = driver.true_objects()
        moved = max(math.dist(a.p_table_object, b.p_table_object) for a, b in zip(before, after, strict=True))
        before = after
        if moved < SETTLE_TICK_MOVE_M:
            break
    return None


def run_case(case: PushCase) -> dict[str, Any]:
    """Predict and execute one push; a JSON-able record of every object's start, real and predicted end."""
    t0 = time.perf_counter()
    config = case.config
    action = _keyframes(config).push(case.object_id, *case.line)
    record: dict[str, Any] = {
        "index": case.index, "swept": len(case.swept_ids), "objects": len(case.scene.objects),
        "line": case.line,
    }
    motion = _motion(config)
    home = np.asarray(config.robot.home_joints_rad, dtype=np.float64)
    try:
        ReachabilityCheck(motion, home, config.robot.push_posture_joints_rad).solve(action)
        chain = StepChain(motion, home, config.robot.gripper.actuation_time_s)
        for phase in PHASES:
            _phases(chain, action, config, phase)
    except TrajectoryError as err:
        return record | {"status": "infeasible", "reason": str(err)[:200], "wall_s": time.perf_counter() - t0}
    world = case.scene.world()
    predicted = PushPredictor(config).predict(world, action)
    after_phase: dict[str, list[Point]] = {}
    driver = PyBulletDriver(config, case.scene)
    driver.connect()
    try:
        try:
            error = _execute(driver, action, config, after_phase)
        except DriverError as err:
            error = f"driver refused: {err}"
        real = driver.true_objects()
        tilts = driver.true_object_tilts_rad()
        heights = driver.true_object_heights_m()
    finally:
        driver.close()
    x_min, x_max, y_min, y_max = config.table.bounds()
    objects = []
    for start, p_real, p_pred in zip(world.objects, real, predicted.objects, strict=True):
        goal = world.goal_for(start.colour)
        x, y = p_real.p_table_object
        objects.append({
            "id": start.object_id,
            "start": start.p_table_object,
            "real": p_real.p_table_object,
            "predicted": p_pred.p_table_object,
            "in_goal": [goal.contains(start.p_table_object), goal.contains(p_real.p_table_object),
                        goal.contains(p_pred.p_table_object)],
            "tilt_rad": tilts[start.object_id],
            "fallen": heights[start.object_id] < 0.0 or not (x_min <= x <= x_max and y_min <= y <= y_max),
        })
    status = "failed" if error is not None else "ok"
    return record | {"status": status, "reason": error, "objects_out": objects, "after_phase": after_phase,
                     "planner_edge_ok": _planner_edge_ok(world, predicted, config),
                     "wall_s": time.perf_counter() - t0}


def _planner_edge_ok(world: WorldState, predicted: WorldState, config: RunConfig) -> bool:
    """Does the prediction pass the greedy planner's edge check (as in GreedyPlanner._usable)?"""
    margin_m = config.object_spec.radius_m + EDGE_SAFETY_M
    moved = {
        o.object_id for o in predicted.objects
        if math.dist(o.p_table_object, world.object(o.object_id).p_table_object) > GREEDY_MOVED_M
    }
    at_edge = set(objects_off_table(predicted, config.table, margin_m)) & moved
    return not at_edge and not objects_off_table(predicted, config.table)


# --- figures ----------------------------------------------------------------------------------------


def _moved(o: dict[str, Any]) -> tuple[bool, bool]:
    return (math.dist(o["start"], o["real"]) > MOVED_M, math.dist(o["start"], o["predicted"]) > MOVED_M)


def _percentiles(errors: Sequence[float]) -> tuple[float | None, float | None]:
    if not errors:
        return None, None
    return float(np.median(errors)), float(np.percentile(errors, 90))


def _error_row(pushes: int, errors: Sequence[float]) -> dict[str, Any]:
    median, p90 = _percentiles(errors)
    return {"pushes": pushes, "objects": len(errors), "median_m": median, "p90_m": p90}


def summarise(records: list[dict[str, Any]], seed: int, wall_s: float) -> dict[str, Any]:
    done = [r for r in records if r["status"] == "ok"]
    errors: list[float] = []
    along: list[float] = []
    by_swept: dict[int, list[float]] = {}
    pushes_by_swept: dict[int, int] = {}
    multi = multi_pred = into_pred = into_true = into_real = into_real_pred = tipped = fallen = 0
    fallen_accepted = before_push = in_retract = 0
    for r in done:
        (sx, sy), (ex, ey) = r["line"]
        d = np.array([ex - sx, ey - sy]) / math.hypot(ex - sx, ey - sy)
        n_real = n_pred = 0
        for o in r["objects_out"]:
            real_moved, pred_moved = _moved(o)
            n_real += real_moved
            n_pred += pred_moved
            tipped += o["tilt_rad"] > TIPPED_RAD and not o["fallen"]
            fallen += o["fallen"]
            fallen_accepted += o["fallen"] and r["planner_edge_ok"]
            i = o["id"]
            before_push += math.dist(o["start"], r["after_phase"]["approach"][i]) > MOVED_M
            in_retract += math.dist(r["after_phase"]["push"][i], o["real"]) > MOVED_M
            was_in, real_in, pred_in = o["in_goal"]
            if pred_moved and pred_in and not was_in:
                into_pred += 1
                into_true += real_in
            if real_moved and real_in and not was_in:
                into_real += 1
                into_real_pred += pred_moved and pred_in
            if (real_moved or pred_moved) and not o["fallen"]:
                error_m = math.dist(o["real"], o["predicted"])
                errors.append(error_m)
                along.append(float((np.asarray(o["real"]) - np.asarray(o["predicted"])) @ d))
                by_swept.setdefault(r["swept"], []).append(error_m)
        multi += n_real >= 2
        pushes_by_swept[r["swept"]] = pushes_by_swept.get(r["swept"], 0) + 1
        multi_pred += n_pred >= 2
    median, p90 = _percentiles(errors)
    return {
        "pushes": len(records),
        "seed": seed,
        "executed": len(done),
        "infeasible": sum(r["status"] == "infeasible" for r in records),
        "failed": sum(r["status"] == "failed" for r in records),
        "moved_objects": len(errors),
        "median_error_m": median,
        "p90_error_m": p90,
        "mean_along_push_error_m": float(np.mean(along)) if along else None,
        "multi_object_fraction": multi / len(done) if done else None,
        "predicted_multi_object_fraction": multi_pred / len(done) if done else None,
        "predicted_into_goal": into_pred,
        "predicted_into_goal_true_share": into_true / into_pred if into_pred else None,
        "real_into_goal": into_real,
        "real_into_goal_predicted_share": into_real_pred / into_real if into_real else None,
        "tipped": tipped,
        "fallen": fallen,
        "planner_edge_rejected": sum(not r["planner_edge_ok"] for r in done),
        "fallen_in_planner_accepted": fallen_accepted,
        "moved_before_push": before_push,
        "moved_after_push": in_retract,
        "error_by_swept": {
            str(k): _error_row(n, by_swept.get(k, [])) for k, n in sorted(pushes_by_swept.items())
        },
        "failures": [f"push {r['index']}: {r['reason']}" for r in records if r["status"] == "failed"],
        "wall_time_s": wall_s,
    }


def _cm(v: float | None) -> str:
    return "n/a" if v is None else f"{100 * v:.2f} cm"


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{100 * v:.1f}%"


def report(s: dict[str, Any]) -> None:
    print(f"pushes {s['pushes']} (seed {s['seed']}): executed {s['executed']}, "
          f"skipped infeasible {s['infeasible']}, failed in execution {s['failed']}")
    print(f"moved objects (> {100 * MOVED_M:.0f} cm real or predicted, not fallen): {s['moved_objects']}")
    print(f"final-position error: median {_cm(s['median_error_m'])}, "
          f"90th percentile {_cm(s['p90_error_m'])}, "
          f"mean along the push (real - predicted) {_cm(s['mean_along_push_error_m'])}")
    print(f"pushes moving >= 2 objects: real {_pct(s['multi_object_fraction'])}, "
          f"predicted {_pct(s['predicted_multi_object_fraction'])}")
    print(f"predicted 'moved into goal': {s['predicted_into_goal']}, "
          f"true {_pct(s['predicted_into_goal_true_share'])}; real moved into goal {s['real_into_goal']}, "
          f"predicted {_pct(s['real_into_goal_predicted_share'])}")
    print(f"objects tipped (> {TIPPED_RAD} rad, on the table): {s['tipped']}, "
          f"fallen off the table: {s['fallen']} ({s['fallen_in_planner_accepted']} in pushes the planner's "
          f"edge check accepts; it rejects {s['planner_edge_rejected']} of the executed pushes)")
    print(f"objects moved > {100 * MOVED_M:.0f} cm by approach/descend: {s['moved_before_push']}, "
          f"by the retract and settling: {s['moved_after_push']}")
    print("error by objects in the swept area:\n  " + "\n  ".join(
        f"{k}: {v['pushes']} pushes {v['objects']} obj, median {_cm(v['median_m'])}, p90 {_cm(v['p90_m'])}"
        for k, v in s["error_by_swept"].items()))
    for line in s["failures"]:
        print(f"  failed {line[:160]}")
    print(f"wall time {s['wall_time_s']:.1f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--pushes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, dest="json_path", help="write the figures as one JSON object")
    args = parser.parse_args()
    t0 = time.perf_counter()
    defaults = config_from_dict({})
    keyframes = _keyframes(defaults)
    rng = np.random.default_rng(args.seed)
    cases = [sample_case(i, defaults, keyframes, rng) for i in range(args.pushes)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        records = list(pool.map(run_case, cases))
    summary = summarise(records, args.seed, time.perf_counter() - t0)
    report(summary)
    if args.json_path:
        # Every push's start, real and predicted end too: the data a calibration can fit against.
        args.json_path.write_text(json.dumps(summary | {"records": records}, indent=1) + "\n")


if __name__ == "__main__":
    main()
