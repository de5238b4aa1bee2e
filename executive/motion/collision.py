"""The arm's collision geometry as points: the URDF's collision meshes plus the gripper's box.

Used to keep every planned configuration off the table before anything moves (the PyBullet driver
otherwise finds out by driving a wrist into it). The meshes come from the same example-robot-data URDF
that kinematics and PyBullet load; the gripper is not in that URDF, so its bounding box (the palm and the
open fingers of executive/drivers/assets/gripper_2f85.urdf) is added on tool0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from executive.motion.kinematics import ur5_mesh_search_dir, ur5_urdf_path
from executive.motion.trajectory import JointVector


@dataclass(frozen=True)
class GripperBox:
    """Bounding box of the gripper in the tool0 frame (closing along y, pointing along z)."""

    half_x_m: float = 0.03  # the palm; the fingers are narrower
    half_y_m: float = 0.0565  # outer faces of the open fingers
    length_m: float = 0.16  # fingertips

    def corners_tool(self) -> NDArray[np.float64]:
        return np.array(
            [
                (sx * self.half_x_m, sy * self.half_y_m, z)
                for sx in (-1.0, 1.0)
                for sy in (-1.0, 1.0)
                for z in (0.0, self.length_m)
            ]
        )


GRIPPER_BOX = GripperBox()


def _vertices(obj: pin.GeometryObject) -> NDArray[np.float64]:
    """Vertices of a mesh, or the corners of a box (the URDF's tiny ee_link box)."""
    geometry = obj.geometry
    if hasattr(geometry, "vertices"):
        return np.asarray(geometry.vertices(), dtype=np.float64)
    if hasattr(geometry, "halfSide"):
        h = np.asarray(geometry.halfSide, dtype=np.float64)
        signs = [(sx, sy, sz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        return np.array(signs, dtype=np.float64) * h
    raise TypeError(f"{obj.name}: unsupported collision geometry {type(geometry).__name__}")


def _all_pairs(n: int) -> NDArray[np.int64]:
    """Every vertex pair: the segments of a convex solid, all inside it (used for boxes)."""
    return np.array([(i, j) for i in range(n) for j in range(i + 1, n)], dtype=np.int64)


def _edges(obj: pin.GeometryObject, n_vertices: int) -> NDArray[np.int64]:
    """Unique (i, j) vertex index pairs of a mesh's triangle edges; all pairs for a box."""
    geometry = obj.geometry
    if not hasattr(geometry, "num_tris"):
        return _all_pairs(n_vertices)
    triangles = np.array(
        [[t[0], t[1], t[2]] for t in (geometry.tri_indices(i) for i in range(geometry.num_tris))],
        dtype=np.int64,
    )
    pairs = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.asarray(np.unique(np.sort(pairs, axis=1), axis=0), dtype=np.int64)


class ArmGeometry:
    """All collision vertices of the arm's links (and the gripper box) for a joint configuration.

    ``edges[link]`` indexes vertex pairs whose segments lie on (meshes) or in (the boxes) the solid, so
    cross-sections can be cut from them (see :mod:`executive.planning.footprint`).
    """

    def __init__(self, gripper: GripperBox = GRIPPER_BOX, tool_frame: str = "tool0") -> None:
        urdf = str(ur5_urdf_path())
        self._model = pin.buildModelFromUrdf(urdf)
        self._data = self._model.createData()
        self._geometry = pin.buildGeomFromUrdf(
            self._model, urdf, pin.GeometryType.COLLISION, package_dirs=[str(ur5_mesh_search_dir())]
        )
        self._geometry_data = pin.GeometryData(self._geometry)
        self._tool_id = int(self._model.getFrameId(tool_frame))
        self._vertices: list[NDArray[np.float64]] = []
        self.link_names: list[str] = []
        self.edges: dict[str, NDArray[np.int64]] = {}
        for obj in self._geometry.geometryObjects:
            vertices = _vertices(obj)
            name = str(self._model.frames[obj.parentFrame].name)
            self._vertices.append(vertices)
            self.link_names.append(name)
            self.edges[name] = _edges(obj, len(vertices))
        self._gripper_tool = gripper.corners_tool()
        self.edges["gripper"] = _all_pairs(len(self._gripper_tool))

    def placements_base(self, q: JointVector) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Each link's collision geometry placement (rotation, translation) in the base frame."""
        q = np.asarray(q, dtype=np.float64)
        pin.forwardKinematics(self._model, self._data, q)
        pin.updateGeometryPlacements(self._model, self._data, self._geometry, self._geometry_data)
        out: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        for index, name in enumerate(self.link_names):
            placement = self._geometry_data.oMg[index]
            out[name] = (np.array(placement.rotation), np.array(placement.translation))
        T_base_tool = pin.updateFramePlacement(self._model, self._data, self._tool_id)
        out["gripper"] = (np.array(T_base_tool.rotation), np.array(T_base_tool.translation))
        return out

    def vertices_local(self, name: str) -> NDArray[np.float64]:
        """A link's collision vertices in its own geometry frame (the gripper box's in tool0)."""
        if name == "gripper":
            return self._gripper_tool
        return self._vertices[self.link_names.index(name)]

    def points_base(self, q: JointVector) -> dict[str, NDArray[np.float64]]:
        """Collision vertices in the base frame, by link name ("gripper" for the gripper box)."""
        return {
            name: self.vertices_local(name) @ R.T + t for name, (R, t) in self.placements_base(q).items()
        }
