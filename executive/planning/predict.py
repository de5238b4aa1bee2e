"""Predict where a push leaves the objects: a top-down 2D pymunk world, as the paper did with Box2D.

Each cylinder is a dynamic disc held back by planar friction against the table: a pivot joint and a
gear joint to the static body, with no position correction (``max_bias = 0``) and forces capped at
Coulomb friction. The pusher is a kinematic bar moved along the push line at the push speed, then the
objects are left to settle. A fresh space per call with a fixed timestep and step count makes every
prediction deterministic and independent of the previous one.

Friction coefficients follow Bullet's (and Chipmunk's) product rule, so the prediction sees the same
pair coefficients as the PyBullet world: table-object = table.friction * object.friction,
object-object = object.friction ** 2, pusher-object = PUSHER_FRICTION * object.friction.
"""

from __future__ import annotations

import math

import pymunk

from executive.config import RunConfig, TableConfig
from executive.planning.actions import PushAction
from executive.planning.keyframes import PUSHER, PusherGeometry
from executive.world import WorldState

GRAVITY_MPS2 = 9.81
TIMESTEP_S = 1.0 / 120.0  # 0.8 mm of pusher travel per step at 0.1 m/s: finer than any contact we care for
SETTLE_MAX_S = 0.5  # Coulomb friction stops a 0.1 m/s disc within ~30 ms; this bounds the tail
SETTLE_SPEED_MPS = 1e-4
SETTLE_CHECK_EVERY = 6
MAX_PUSH_STEPS = 20_000  # bounds a predict() call whatever the push length (2.8 min of pushing)
SOLVER_ITERATIONS = 20
COLLISION_SLOP_M = 5e-4  # pymunk's default 0.1 assumes pixels
PUSHER_FRICTION = 0.5  # PyBullet's default lateral friction, which the robot links keep
# Uniform pressure under a disc of radius r: mean lever arm 2r/3 for the frictional torque.
TORSION_LEVER_FRACTION = 2.0 / 3.0


def objects_off_table(world: WorldState, table: TableConfig, margin_m: float = 0.0) -> tuple[int, ...]:
    """Ids of objects whose centre is past a table edge (they fall), or within ``margin_m`` of one."""
    x_min, x_max, y_min, y_max = table.bounds()
    return tuple(
        o.object_id
        for o in world.objects
        if not (
            x_min + margin_m <= o.p_table_object[0] <= x_max - margin_m
            and y_min + margin_m <= o.p_table_object[1] <= y_max - margin_m
        )
    )


class PushPredictor:
    """Outcome of a push on the table, in the table frame."""

    def __init__(self, config: RunConfig, pusher: PusherGeometry = PUSHER) -> None:
        spec = config.object_spec
        self._radius_m = spec.radius_m
        self._mass_kg = spec.mass_kg
        self._object_friction = spec.friction
        self._table_object_mu = config.table.friction * spec.friction
        self._pusher = pusher

    def predict(self, world: WorldState, action: PushAction) -> WorldState:
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = SOLVER_ITERATIONS
        space.collision_slop = COLLISION_SLOP_M
        bodies = [self._add_disc(space, o.p_table_object) for o in world.objects]
        sx, sy = action.p_table_start
        ex, ey = action.p_table_end
        length_m = math.hypot(ex - sx, ey - sy)
        pusher = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        pusher.position = (sx, sy)
        if length_m > 1e-9:
            pusher.angle = math.atan2(ey - sy, ex - sx)
        bar = pymunk.Poly.create_box(pusher, (self._pusher.width_m, self._pusher.length_m))
        bar.friction = PUSHER_FRICTION
        space.add(pusher, bar)

        n_push = min(MAX_PUSH_STEPS, math.ceil(length_m / (action.speed_mps * TIMESTEP_S)))
        if n_push > 0:
            # Exact arrival at the push end: the speed is rounded, not the distance.
            duration_s = n_push * TIMESTEP_S
            pusher.velocity = ((ex - sx) / duration_s, (ey - sy) / duration_s)
            for _ in range(n_push):
                space.step(TIMESTEP_S)
        pusher.velocity = (0.0, 0.0)
        n_settle = math.ceil(SETTLE_MAX_S / TIMESTEP_S)
        for i in range(n_settle):
            space.step(TIMESTEP_S)
            if i % SETTLE_CHECK_EVERY == 0 and all(b.velocity.length < SETTLE_SPEED_MPS for b in bodies):
                break
        moved = tuple(
            o.moved_to((float(b.position.x), float(b.position.y)))
            for o, b in zip(world.objects, bodies, strict=True)
        )
        return world.with_objects(moved)

    def _add_disc(self, space: pymunk.Space, p_table: tuple[float, float]) -> pymunk.Body:
        r, m = self._radius_m, self._mass_kg
        body = pymunk.Body(m, pymunk.moment_for_circle(m, 0.0, r))
        body.position = p_table
        shape = pymunk.Circle(body, r)
        shape.friction = self._object_friction
        shape.elasticity = 0.0
        normal_force_n = m * GRAVITY_MPS2
        slide = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0), (0.0, 0.0))
        slide.max_bias = 0.0
        slide.max_force = self._table_object_mu * normal_force_n
        spin = pymunk.GearJoint(space.static_body, body, 0.0, 1.0)
        spin.max_bias = 0.0
        spin.max_force = self._table_object_mu * normal_force_n * TORSION_LEVER_FRACTION * r
        space.add(body, shape, slide, spin)
        return body
