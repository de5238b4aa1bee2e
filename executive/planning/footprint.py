"""What the arm presents to the objects: its collision geometry cut to the objects' height band.

The objects are upright cylinders standing on the table, so a link touches one exactly when the link's
part between the table top and the objects' tops, seen from above, overlaps the object's disc. Each
link's cut is the convex hull of its vertices inside the band and of its edges' crossings of the band's
two planes; for a convex solid that hull *is* the projection of the solid inside the band, for the
UR5's (nearly convex, tube-like) link meshes it closes their concavities, which a pusher never reaches
into anyway. Polygons are in the table frame, counter-clockwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from executive.geometry import Matrix4
from executive.motion.collision import ArmGeometry
from executive.motion.trajectory import JointVector

MIN_POLYGON_AREA_M2 = 1e-6  # slivers (a link grazing the band) are left out: pymunk needs area
# Links that can reach down into the band in any posture the planner uses; the base, shoulder and upper
# arm stay above the objects' tops (0.115 m) whenever the tool is at push height in front of the robot.
RIGID_ROTATION_TOLERANCE = 1e-6  # rotation matrix entries: 1e-6 moves a point 0.3 m out by 0.3 um
RIGID_HEIGHT_TOLERANCE_M = 1e-6
DEFAULT_LINKS = (
    "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link",
    "gripper_palm", "gripper_finger_left", "gripper_finger_right",
)


@dataclass(frozen=True, eq=False)
class LinkFootprint:
    """One link's cut through the band: a convex polygon (N, 2) in the table frame."""

    link: str
    polygon_table: NDArray[np.float64]


def _hull(points: NDArray[np.float64]) -> NDArray[np.float64] | None:
    if len(points) < 3:
        return None
    hull = cv2.convexHull(points.astype(np.float32), clockwise=False).reshape(-1, 2).astype(np.float64)
    if len(hull) < 3:
        return None
    x, y = hull[:, 0], hull[:, 1]
    area = 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(y[:-1], x[1:]) + x[-1] * y[0] - y[-1] * x[0])
    if abs(area) < MIN_POLYGON_AREA_M2:
        return None
    return hull if area > 0 else hull[::-1].copy()


def band_section(
    points_table: NDArray[np.float64], edges: NDArray[np.int64], z_low_m: float, z_high_m: float
) -> NDArray[np.float64] | None:
    """Top-down hull of a solid's part with z in [z_low_m, z_high_m]; None if it misses the band."""
    z = points_table[:, 2]
    if float(z.min()) > z_high_m or float(z.max()) < z_low_m:
        return None
    inside = points_table[(z >= z_low_m) & (z <= z_high_m), :2]
    pieces = [inside]
    za, zb = z[edges[:, 0]], z[edges[:, 1]]
    for plane in (z_low_m, z_high_m):
        crossing = (za - plane) * (zb - plane) < 0.0
        if np.any(crossing):
            a = points_table[edges[crossing, 0]]
            b = points_table[edges[crossing, 1]]
            t = (plane - a[:, 2]) / (b[:, 2] - a[:, 2])
            pieces.append(a[:, :2] + t[:, None] * (b[:, :2] - a[:, :2]))
    return _hull(np.concatenate(pieces))


class ArmFootprint:
    """The arm's cut through the height band ``[z_low_m, z_high_m]`` of the table frame, per link."""

    def __init__(
        self,
        geometry: ArmGeometry,
        T_table_base: Matrix4,
        z_high_m: float,
        z_low_m: float = 0.0,
        links: Sequence[str] = DEFAULT_LINKS,
    ) -> None:
        if z_high_m <= z_low_m:
            raise ValueError(f"empty height band [{z_low_m}, {z_high_m}] m")
        self._geometry = geometry
        T = np.asarray(T_table_base, dtype=np.float64)
        self._R, self._t = T[:3, :3], T[:3, 3]
        self.z_low_m = z_low_m
        self.z_high_m = z_high_m
        self.links = tuple(links)

    def at(self, q: JointVector) -> tuple[LinkFootprint, ...]:
        """The links' polygons at joints ``q``, in ``self.links`` order; links missing the band left out."""
        return self.along([q])[0]

    def along(self, qs: Sequence[JointVector]) -> list[tuple[LinkFootprint, ...]]:
        """Footprints at each of a sequence of joint configurations (e.g. samples of one push line).

        A link whose orientation and height did not change since the previous configuration (on a push
        line: tool0 and the links rigid with it in their orientation) is not cut again: its polygon is
        the previous one, translated.
        """
        out: list[tuple[LinkFootprint, ...]] = []
        previous: dict[str, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]] = {}
        for q in qs:
            placements = self._geometry.placements_base(q)
            cuts = []
            for name in self.links:
                R_base, t_base = placements[name]
                R_table, t_table = self._R @ R_base, self._R @ t_base + self._t
                before = previous.get(name)
                if (
                    before is not None
                    and float(np.max(np.abs(before[0] - R_table))) < RIGID_ROTATION_TOLERANCE
                    and abs(float(before[1][2] - t_table[2])) < RIGID_HEIGHT_TOLERANCE_M
                ):
                    polygon = None if before[2] is None else before[2] + (t_table[:2] - before[1][:2])
                else:
                    p_table = self._geometry.vertices_local(name) @ R_table.T + t_table
                    polygon = band_section(p_table, self._geometry.edges[name], self.z_low_m, self.z_high_m)
                previous[name] = (R_table, t_table, polygon)
                if polygon is not None:
                    cuts.append(LinkFootprint(name, polygon))
            out.append(tuple(cuts))
        return out


# --- planar queries on convex polygons --------------------------------------------------------------


def points_polygon_distance(polygon: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each of ``points`` (P, 2) to a convex CCW polygon; 0 inside."""
    a = polygon[None, :, :]
    ab = np.concatenate([polygon[1:], polygon[:1]])[None, :, :] - a
    ap = points[:, None, :] - a
    cross = ab[..., 0] * ap[..., 1] - ab[..., 1] * ap[..., 0]
    inside = np.all(cross >= 0.0, axis=1)
    t = np.clip(np.sum(ap * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-18), 0.0, 1.0)
    gap = ap - t[..., None] * ab
    distance = np.sqrt(np.min(np.sum(gap * gap, axis=2), axis=1))
    return np.where(inside, 0.0, distance)


def footprints_hit_discs(
    footprints: Sequence[LinkFootprint], centres: NDArray[np.float64], radius_m: float,
    offset_xy: NDArray[np.float64] | None = None,
) -> list[int]:
    """Indices of the discs that overlap any footprint (shifted by ``offset_xy``)."""
    shift = np.zeros(2) if offset_xy is None else np.asarray(offset_xy, dtype=np.float64)
    points = np.asarray(centres, dtype=np.float64).reshape(-1, 2) - shift
    return [int(i) for i in np.flatnonzero(_hits(footprints, points, radius_m))]


def _hits(
    footprints: Sequence[LinkFootprint], points: NDArray[np.float64], radius_m: float
) -> NDArray[np.bool_]:
    """Which points lie within ``radius_m`` of any footprint; exact distances only near a polygon's box."""
    hit = np.zeros(len(points), dtype=bool)
    for f in footprints:
        lo, hi = f.polygon_table.min(axis=0) - radius_m, f.polygon_table.max(axis=0) + radius_m
        near = np.flatnonzero(~hit & np.all((points >= lo) & (points <= hi), axis=1))
        if len(near):
            hit[near] |= points_polygon_distance(f.polygon_table, points[near]) < radius_m
    return hit


def first_clear_shift(
    footprints: Sequence[LinkFootprint], centres: NDArray[np.float64], radius_m: float,
    direction: NDArray[np.float64], shifts_m: NDArray[np.float64],
) -> float | None:
    """The first of ``shifts_m`` (increasing) by which the footprints, moved along ``direction``, clear
    every disc; None when none does."""
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    moved = (c[None, :, :] - shifts_m[:, None, None] * np.asarray(direction)[None, None, :]).reshape(-1, 2)
    blocked = _hits(footprints, moved, radius_m).reshape(len(shifts_m), len(c)).any(axis=1)
    free = np.flatnonzero(~blocked)
    return float(shifts_m[free[0]]) if len(free) else None


def leading_extent_m(
    footprints: Sequence[LinkFootprint], p_origin: NDArray[np.float64], d: NDArray[np.float64],
    lateral_m: float, radius_m: float, samples: int = 9,
) -> float | None:
    """How far ahead of ``p_origin`` along ``d`` a disc at ``lateral_m`` to the left touches the footprints.

    That is the disc centre's along-``d`` coordinate at first contact when the footprints advance along
    ``d`` and the disc waits ahead: the furthest-forward boundary point within the disc's lateral span,
    plus the disc's half chord there. None when nothing lies within that span.
    """
    n = np.array([-d[1], d[0]])
    offsets = np.linspace(-radius_m, radius_m, samples)
    chord = np.sqrt(np.maximum(radius_m * radius_m - offsets * offsets, 0.0))
    best: float | None = None
    for f in footprints:
        rel = f.polygon_table - p_origin
        front = _max_along_at(rel @ d, rel @ n, lateral_m + offsets)
        reached = ~np.isnan(front)
        if np.any(reached):
            value = float(np.max(front[reached] + chord[reached]))
            best = value if best is None else max(best, value)
    return best


def _max_along_at(
    along: NDArray[np.float64], across: NDArray[np.float64], lateral_m: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per lateral position, the largest ``along`` where the polygon boundary crosses it (NaN if none)."""
    a_next = np.concatenate([along[1:], along[:1]])
    c_next = np.concatenate([across[1:], across[:1]])
    c0, c1, a0, a1 = across[None, :], c_next[None, :], along[None, :], a_next[None, :]
    u = lateral_m[:, None]
    spans = (c0 - u) * (c1 - u) <= 0.0  # (L, edges)
    dc = c1 - c0
    flat = np.abs(dc) < 1e-12
    t = np.where(flat, 0.0, (u - c0) / np.where(flat, 1.0, dc))
    values = np.where(flat, np.maximum(a0, a1), a0 + t * (a1 - a0))
    front = np.max(np.where(spans, values, -np.inf), axis=1)
    return np.asarray(np.where(np.any(spans, axis=1), front, np.nan), dtype=np.float64)
