"""Scenes: the seeded generator of the reference setup, explicit scenes from config, the mounting.

Same seed, same scene, bit for bit: the generator draws only from the ``numpy.random.Generator`` it is
given, in a fixed order (goals first, then the colours, then positions object by object).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from executive.config import Area, ConfigError, MountingConfig, ScenarioConfig
from executive.geometry import Matrix4, make_transform, rot_z
from executive.world import Colour, GoalRegion, ObjectState, WorldState

MAX_SAMPLING_ATTEMPTS = 10_000


@dataclass(frozen=True)
class Scene:
    objects: tuple[ObjectState, ...]
    goals: tuple[GoalRegion, ...]

    def world(self) -> WorldState:
        return WorldState(objects=self.objects, goals=self.goals)


def episode_rngs(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The episode's scene and planning generators, both spawned from the one seed.

    Spawning keeps the scene identical for every method on a seed, whatever the planner draws later.
    """
    scene_seq, plan_seq = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(scene_seq), np.random.default_rng(plan_seq)


def sensor_rng(seed: int) -> np.random.Generator:
    """The episode's sensor-noise generator: a third child of the seed, so scene and plans are unchanged."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2,)))


def T_table_base(mounting: MountingConfig) -> Matrix4:
    return make_transform(rot_z(mounting.yaw_rad), mounting.p_table_base_m)


def _uniform_in(area: Area, rng: np.random.Generator, field: str) -> tuple[float, float]:
    x_min, x_max, y_min, y_max = area.bounds()
    if not all(math.isfinite(v) for v in (x_min, x_max, y_min, y_max, x_max - x_min, y_max - y_min)):
        raise ConfigError(f"{field}: {area.size_xy_m[0]} x {area.size_xy_m[1]} m is too large to sample from")
    return (float(rng.uniform(x_min, x_max)), float(rng.uniform(y_min, y_max)))


def generate_scene(config: ScenarioConfig, rng: np.random.Generator) -> Scene:
    """The reference setup's random scene, or the explicit one when the config lists objects/goals."""
    if config.goals is not None:
        goals = tuple(GoalRegion(g.colour, g.xy_m, config.goal_radius_m) for g in config.goals)
    else:
        goals = _sample_goals(config, rng)
    if config.objects is not None:
        objects = tuple(
            ObjectState(i, o.colour, o.xy_m) for i, o in enumerate(config.objects)
        )
        _check_separation(objects, config.min_separation_m)
    else:
        objects = _sample_objects(config, rng)
    return Scene(objects=objects, goals=goals)


def _sample_goals(config: ScenarioConfig, rng: np.random.Generator) -> tuple[GoalRegion, ...]:
    for _ in range(MAX_SAMPLING_ATTEMPTS):
        red = _uniform_in(config.goal_area, rng, "scenario.goal_area")
        blue = _uniform_in(config.goal_area, rng, "scenario.goal_area")
        if math.dist(red, blue) >= 2 * config.goal_radius_m:
            return (
                GoalRegion(Colour.RED, red, config.goal_radius_m),
                GoalRegion(Colour.BLUE, blue, config.goal_radius_m),
            )
    w, h = config.goal_area.size_xy_m
    raise ConfigError(
        f"scenario.goal_area: {w} x {h} m is too small for two goal circles of radius "
        f"{config.goal_radius_m} m (scenario.goal_radius_m) that do not overlap: none found in "
        f"{MAX_SAMPLING_ATTEMPTS} tries"
    )


def _balanced_colours(n: int, rng: np.random.Generator) -> list[Colour]:
    """Half red, half blue (the odd one drawn at random), in random order.

    Independent coin flips (the reference code) put 7 or more objects of one colour in a third of the
    10-object scenes, and 7 cylinders of r = 0.033 m do not fit a 0.10 m goal with a gripper around them.
    """
    n_red = n // 2 + (int(rng.integers(2)) if n % 2 else 0)
    colours = [Colour.RED] * n_red + [Colour.BLUE] * (n - n_red)
    return [colours[i] for i in rng.permutation(n)]


def _sample_objects(config: ScenarioConfig, rng: np.random.Generator) -> tuple[ObjectState, ...]:
    objects: list[ObjectState] = []
    for object_id, colour in enumerate(_balanced_colours(config.n_objects, rng)):
        for _ in range(MAX_SAMPLING_ATTEMPTS):
            p = _uniform_in(config.object_area, rng, "scenario.object_area")
            if all(math.dist(p, o.p_table_object) >= config.min_separation_m for o in objects):
                objects.append(ObjectState(object_id, colour, p))
                break
        else:
            w, h = config.object_area.size_xy_m
            raise ConfigError(
                f"scenario.n_objects: {config.n_objects} objects do not fit in scenario.object_area "
                f"({w} x {h} m) {config.min_separation_m} m apart (scenario.min_separation_m): only "
                f"{len(objects)} placed in {MAX_SAMPLING_ATTEMPTS} tries; enlarge the area or place fewer"
            )
    return tuple(objects)


def _check_separation(objects: tuple[ObjectState, ...], min_separation_m: float) -> None:
    for i, a in enumerate(objects):
        for b in objects[i + 1 :]:
            if math.dist(a.p_table_object, b.p_table_object) < min_separation_m:
                raise ConfigError(
                    f"scenario.objects: objects {a.object_id} and {b.object_id} are closer than "
                    f"{min_separation_m} m"
                )
