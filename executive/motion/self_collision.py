"""Self-collision of the UR5 and its gripper box, on the URDF's collision meshes (pinocchio + coal).

The table check (:mod:`executive.motion.collision`) cannot see the arm folding into itself: a wrist
turned so that the open fingers cross the forearm, or a joint move that brings the gripper down
through the base plate, is reachable and clear of the table. Built once (loads the meshes); a check
is then one forward kinematics plus coal on the active pairs: 20-40 µs when free, 0.1-0.2 ms
when something collides (coal then descends to the triangles).

Active pairs: every pair of geometries on different joints, minus

- the SRDF's disabled pairs (neighbours that touch at their shared joint by construction);
- ee_link (the URDF's 1 cm cube on the flange, inside wrist_3_link's mesh) with every link whose
  pair with wrist_3_link the SRDF disables: it is part of wrist_3 and gets the same exclusions;
- the gripper with wrist_3_link and ee_link, the links it is bolted to. Pinocchio does not pair
  geometries on the same joint, so these pairs never exist; they are removed by name anyway so the
  intent does not rest on that detail.

wrist_1_link and wrist_2_link stay paired with the gripper: their poses relative to it depend only on
q5 and q6, and over all of q5 and q6 (a 5° x 10° grid) they keep 2.9 cm and 3.5 cm from the box (that
clearance is what caps ``margin_m``). No pair had to be dropped for colliding at the home joints:
with the exclusions above, home and the push posture are free at every q6.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from executive.motion.collision import GRIPPER_BOX, GripperBox
from executive.motion.kinematics import ur5_mesh_search_dir, ur5_urdf_path
from executive.motion.trajectory import JointVector, TrajectoryError

GRIPPER_NAME = "gripper"
# Parts closer than this count as colliding: a little slack for the meshes and the tracking error.
SELF_COLLISION_MARGIN_M = 0.005
# wrist_1_link comes within 2.9 cm of the gripper box at some q5, q6 without ever touching it; a
# margin near that would report it in ordinary postures.
MAX_MARGIN_M = 0.025
_GRIPPER_MOUNT_LINKS = ("wrist_3_link", "ee_link")


def ur5_srdf_path() -> Path:
    """The ur5.srdf shipped next to the URDF (``.../ur_description/srdf/ur5.srdf``)."""
    path = ur5_urdf_path().parents[1] / "srdf" / "ur5.srdf"
    if not path.is_file():
        raise FileNotFoundError(f"no SRDF at {path}: example-robot-data is expected to ship it")
    return path


def _has_pair(geometry: pin.GeometryModel, a: int, b: int) -> bool:
    return bool(geometry.existCollisionPair(pin.CollisionPair(min(a, b), max(a, b))))


def _remove_pair(geometry: pin.GeometryModel, a: int, b: int) -> None:
    if _has_pair(geometry, a, b):
        geometry.removeCollisionPair(pin.CollisionPair(min(a, b), max(a, b)))


class SelfCollision:
    """Which pairs of UR5 links (and the gripper box, named "gripper") touch at a configuration."""

    def __init__(
        self,
        gripper: GripperBox = GRIPPER_BOX,
        margin_m: float = SELF_COLLISION_MARGIN_M,
        tool_frame: str = "tool0",
    ) -> None:
        if not 0.0 <= margin_m < MAX_MARGIN_M:
            raise ValueError(f"margin_m must be in [0, {MAX_MARGIN_M}) m, got {margin_m}")
        self.margin_m = margin_m
        urdf = str(ur5_urdf_path())
        self._model = pin.buildModelFromUrdf(urdf)
        self._data = self._model.createData()
        geometry = pin.buildGeomFromUrdf(
            self._model, urdf, pin.GeometryType.COLLISION, package_dirs=[str(ur5_mesh_search_dir())]
        )
        tool_id = int(self._model.getFrameId(tool_frame))
        tool = self._model.frames[tool_id]
        # tool0 in its joint's frame, then out along tool z to the box centre.
        joint_M_box = tool.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5 * gripper.length_m]))
        # pin.coal is the coal module itself; through pinocchio it is typed (as Any) without stubs.
        box = pin.coal.Box(2.0 * gripper.half_x_m, 2.0 * gripper.half_y_m, gripper.length_m)
        geometry.addGeometryObject(
            pin.GeometryObject(GRIPPER_NAME, tool.parentJoint, tool_id, joint_M_box, box)
        )
        names = [
            GRIPPER_NAME if obj.name == GRIPPER_NAME else str(self._model.frames[obj.parentFrame].name)
            for obj in geometry.geometryObjects
        ]

        geometry.addAllCollisionPairs()  # pairs across different joints only
        pin.removeCollisionPairs(self._model, geometry, str(ur5_srdf_path()))
        wrist_3, ee_link = names.index("wrist_3_link"), names.index("ee_link")
        for other in range(len(names)):
            if other not in (wrist_3, ee_link) and not _has_pair(geometry, other, wrist_3):
                _remove_pair(geometry, other, ee_link)
        for link in _GRIPPER_MOUNT_LINKS:
            _remove_pair(geometry, names.index(link), names.index(GRIPPER_NAME))

        self._geometry = geometry
        self._geometry_data = pin.GeometryData(geometry)
        if margin_m > 0.0:
            n = len(names)
            self._geometry_data.setSecurityMargins(geometry, np.full((n, n), margin_m), True, True)
        self.pairs: tuple[tuple[str, str], ...] = tuple(
            (names[p.first], names[p.second]) for p in geometry.collisionPairs
        )
        """The active pairs, by link name, in the order ``colliding_pairs`` reports them."""

    def colliding_pairs(self, q: JointVector | tuple[float, ...]) -> list[tuple[str, str]]:
        """Pairs closer than ``margin_m`` (or overlapping) at joint positions ``q``; empty when free."""
        q_arr = np.asarray(q, dtype=np.float64).reshape(-1)
        if q_arr.shape != (self._model.nq,):
            raise ValueError(f"expected {self._model.nq} joint values, got {q_arr.shape[0]}")
        model, data, geometry, geometry_data = self._model, self._data, self._geometry, self._geometry_data
        if not pin.computeCollisions(model, data, geometry, geometry_data, q_arr, False):
            return []
        results = geometry_data.collisionResults
        return [pair for pair, result in zip(self.pairs, results, strict=True) if result.isCollision()]

    def check(self, q: JointVector | tuple[float, ...], where: str) -> None:
        """Raise TrajectoryError naming every colliding pair and ``where`` (a keyframe, a joint move)."""
        pairs = self.colliding_pairs(q)
        if pairs:
            names = ", ".join(f"{a}/{b}" for a, b in pairs)
            raise TrajectoryError(f"self-collision {names} at {where}")
