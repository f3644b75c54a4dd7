"""The replay's one camera: it frames the arm over the run and both paths, for the live view
and the standalone page alike (:func:`replay_camera`, :func:`set_camera`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from scara.core.errors import ScaraError
from scara.model import kinematics as kin
from scara.model.robot import Robot
from scara.views.replay_arm import RX90, _placements, _translation, _visuals
from scara.views.replay_run import _ghost_configurations, as_arrays

if TYPE_CHECKING:
    from scara.motion.simulation import SimResult

FOV = 45.0  # [deg] vertical field of view of the replay's camera (Meshcat's own is 75)
ASPECT = 4 / 3  # width / height the view is framed for; wider windows show more around it
MARGIN = 0.85  # the framed points fill at most this fraction of the half-width and half-height
ELEVATION = 30.0  # [deg] of the camera above the horizontal through its target
AZIMUTH = -45.0  # [deg] of the camera from the direction base -> centre of the scene
CAMERA_SAMPLES = 200  # configurations of the run whose arm is framed (evenly spread)


@dataclass(frozen=True)
class Camera:
    """Where the replay's camera starts, in the robot's world frame (z up).

    Every point it was framed for projects inside the view of a perspective camera at
    ``position`` looking at ``target`` (up: +z) with vertical field of view ``fov``, in a
    window of ``aspect`` (width / height) or wider, within ``margin`` of the half-extents.
    """

    position: np.ndarray  # (3,) [m] the camera
    target: np.ndarray  # (3,) [m] the point it looks at and orbits about
    fov: float  # [deg] vertical field of view
    aspect: float  # width / height of the narrowest window the framing holds for
    margin: float  # fraction of the half-width and half-height the points fill at most


def frame_points(
    points: np.ndarray,
    azimuth: float,
    elevation: float = ELEVATION,
    fov: float = FOV,
    aspect: float = ASPECT,
    margin: float = MARGIN,
) -> Camera:
    """The closest camera, seen from ``azimuth`` and ``elevation`` [deg], that holds ``points``.

    ``points`` (M, 3) [m] in the world frame. The target starts at the centre of their bounding
    box and is moved (three passes) until their projection is centred in the view; the distance
    is then the smallest at which every point is inside ``margin`` of the frustum:
    ``|x_i| <= margin tan(fov_h / 2) depth_i`` and the same for ``y_i``.

    Raises:
        ScaraError: ``points`` is not a non-empty finite (M, 3) array, or ``elevation`` is
            not within +-89 deg (the view would have no up direction).
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ScaraError(f"the camera frames (M, 3) points, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ScaraError("the camera frames finite points; some are NaN or infinite")
    if not abs(elevation) <= 89.0:
        raise ScaraError(f"the camera's elevation must be within +-89 deg, got {elevation!r}")
    a, e = np.radians(azimuth), np.radians(elevation)
    back = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])  # target -> camera
    right = np.cross(-back, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -back)
    tan_v = margin * np.tan(np.radians(fov) / 2)
    tan_h = aspect * tan_v
    target = (points.min(axis=0) + points.max(axis=0)) / 2
    for recentre in (True, True, True, False):
        v = points - target
        x, y, along = v @ right, v @ up, v @ back
        dist = max(
            float(np.max(along + np.abs(x) / tan_h)),
            float(np.max(along + np.abs(y) / tan_v)),
            float(np.max(along)) + 0.05,  # every point 5 cm or more in front of the camera
        )
        if recentre:
            depth = dist - along
            sx, sy = x / (depth * tan_h), y / (depth * tan_v)  # in [-1, 1]: inside the margin
            shift_x = (sx.max() + sx.min()) / 2 * dist * tan_h
            shift_y = (sy.max() + sy.min()) / 2 * dist * tan_v
            target = target + shift_x * right + shift_y * up
    return Camera(target + dist * back, target, float(fov), float(aspect), float(margin))


def replay_camera(
    robot: Robot, run: Mapping[str, np.ndarray] | SimResult, ghost: bool = True
) -> Camera:
    """The camera of every replay, live or standalone: the arm over the run and the paths.

    It frames the bounding boxes of the arm's visuals at :data:`CAMERA_SAMPLES`
    configurations spread over the run (and the ghost's), the desired path ``x_ref`` and the
    actual one ``x``, seen from :data:`AZIMUTH` about the direction from the base to their
    centre and from :data:`ELEVATION` above it.
    """
    arrays = as_arrays(run)
    visuals = _visuals(robot)
    links = [name for name in visuals if robot.model.existFrame(name)]
    q = np.asarray(arrays["q"])
    configurations = [q[np.unique(np.linspace(0, len(q) - 1, CAMERA_SAMPLES).astype(int))]]
    q_ghost = _ghost_configurations(robot, arrays) if ghost else None
    if q_ghost is not None:
        configurations.append(q_ghost[:: max(1, len(q_ghost) // CAMERA_SAMPLES)])
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T  # box corners
    corners = []
    for qk in np.concatenate(configurations):
        for link, oMl in zip(links, _placements(robot, links, qk)):
            for v in visuals[link]:
                T = oMl @ v.T
                corners.append(T[:3, 3] + (signs * v.half) @ T[:3, :3].T)
    points = [np.concatenate(corners)] if corners else [np.zeros((1, 3))]  # else: the base
    for key in ("x_ref", "x"):
        if key in arrays:
            p = np.asarray(arrays[key])[:, :3]
            points.append(p[np.all(np.isfinite(p), axis=1)])
    cloud = np.concatenate(points)
    centre = (cloud.min(axis=0) + cloud.max(axis=0)) / 2
    base = kin.geometry(robot).base_xy  # [m] axis of joint 1
    heading = np.degrees(np.arctan2(centre[1] - base[1], centre[0] - base[0]))
    return frame_points(cloud, azimuth=heading + AZIMUTH, elevation=ELEVATION)


def set_camera(vis, camera: Camera) -> None:
    """Start ``vis`` (a meshcat Visualizer) at ``camera``.

    Meshcat's orbit controls look at the world origin and orbit about it, whatever the
    transform of ``/Cameras/default``; so the scene, the grid and the axes are moved by
    ``-target`` and the camera put at ``position - target``: the view is the same, and a drag
    orbits about the target.
    """
    shift = _translation(-camera.target)
    for node in (vis, vis["/Grid"], vis["/Axes"]):
        node.set_transform(shift)
    vis["/Cameras/default"].set_transform(np.eye(4))
    lens = vis["/Cameras/default/rotated/<object>"]
    offset = RX90[:3, :3].T @ (camera.position - camera.target)  # in the y-up "rotated" frame
    lens.set_property("position", [float(c) for c in offset])
    lens.set_property("fov", camera.fov)
