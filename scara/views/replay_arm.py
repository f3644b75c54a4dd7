"""The arm as a replay draws it: the URDF's visual shapes and where they are along a run.

The visual geometry (boxes, cylinders and spheres; meshes are not drawn) is read with
yourdfpy and each link placed with Pinocchio's frame placements. Meshcat is imported here, on
first use (:func:`_meshcat`), with an install hint if it is missing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
import yourdfpy

from scara.core.errors import ScaraError
from scara.model.robot import Robot

RX90 = np.array(
    [[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]
)  # Meshcat cylinders lie along y; also the camera's "rotated" frame (three.js is y-up)


def _meshcat():
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError:  # pragma: no cover
        raise ScaraError("the replay needs meshcat: pip install meshcat") from None
    return meshcat


def _rgba_hex(rgba) -> tuple[int, float]:
    r, g, b, a = (list(rgba) + [1.0] * 4)[:4]
    return (int(r * 255) << 16) + (int(g * 255) << 8) + int(b * 255), float(a)


class _Visual(NamedTuple):
    shape: object  # meshcat geometry
    T: np.ndarray  # (4, 4) transform link -> visual
    color: int  # 0xRRGGBB
    half: np.ndarray  # (3,) [m] half-extents of the shape's bounding box, in the visual frame


def _visuals(robot: Robot) -> dict[str, list[_Visual]]:
    """link name -> the link's visuals (boxes, cylinders and spheres of the URDF)."""
    mc = _meshcat()
    g = mc.geometry
    doc = yourdfpy.URDF.load(str(robot.urdf_path), build_scene_graph=False, load_meshes=False).robot
    colors = {m.name: m.color.rgba for m in doc.materials if m.color is not None}
    out: dict[str, list] = {}
    for link in doc.links:
        for v in link.visuals:
            geo, T = (
                v.geometry,
                np.asarray(v.origin if v.origin is not None else np.eye(4), dtype=float),
            )
            if geo.box is not None:
                shape = g.Box(list(map(float, geo.box.size)))
                half = np.asarray(geo.box.size, dtype=float) / 2
            elif geo.cylinder is not None:
                length, radius = float(geo.cylinder.length), float(geo.cylinder.radius)
                shape, T = g.Cylinder(length, radius), T @ RX90
                half = np.array([radius, length / 2, radius])  # along y, as Meshcat draws it
            elif geo.sphere is not None:
                shape = g.Sphere(float(geo.sphere.radius))
                half = np.full(3, float(geo.sphere.radius))
            else:
                continue  # meshes are not drawn in the replay
            mat = v.material
            rgba = (
                mat.color.rgba
                if mat is not None and mat.color is not None
                else colors.get(getattr(mat, "name", ""), (0.6, 0.6, 0.6, 1))
            )
            out.setdefault(link.name, []).append(_Visual(shape, T, _rgba_hex(rgba)[0], half))
    return out


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _placements(robot: Robot, links: list[str], q: np.ndarray) -> list[np.ndarray]:
    m, d = robot.model, robot.data
    pin.framesForwardKinematics(m, d, q)
    return [d.oMf[m.getFrameId(name)].homogeneous.copy() for name in links]
