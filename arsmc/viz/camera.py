"""Where to look from: a camera that frames the whole motion.

The bundled meshcat viewer orbits about the world origin, so the scene is shifted to
put the centre of the motion there (the robot, the grid and the axes move together)
and the camera is placed on a sphere around it. A planar motion, such as the Kelly
arm's, is seen almost face on; anything else from the front right, slightly above.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .commands import Command, set_property, set_transform

__all__ = ["CameraView", "frame_points"]

_VERTICAL_FOV = np.deg2rad(75.0)  # the viewer's default perspective camera
_PLANAR = 1e-3  # smallest over largest spread of a motion treated as planar
_ELEVATION = np.deg2rad(12.0)
_AZIMUTH_TILT = np.deg2rad(12.0)


@dataclass(frozen=True)
class CameraView:
    """A camera looking at the origin of the shifted scene.

    Attributes:
        offset: Translation applied to the scene so that its centre is at the origin [m].
        position: Camera position in world coordinates, after the shift [m].
        radius: Radius of the sphere that holds the motion [m].
    """

    offset: np.ndarray
    position: np.ndarray
    radius: float

    def commands(self, shifted: tuple[str, ...]) -> list[Command]:
        """Viewer commands that shift ``shifted`` paths and place the camera."""
        shift = np.eye(4)
        shift[:3, 3] = self.offset
        commands = [set_transform(path, shift) for path in shifted]
        # The camera hangs below a node that turns the viewer's y-up into z-up.
        x, y, z = self.position
        local = [float(x), float(z), float(-y)]
        commands.append(set_property("/Cameras/default/rotated/<object>", "position", local))
        return commands

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel coordinates (column, row) of world points in a ``width`` x ``height`` view."""
        points = np.asarray(points, dtype=float).reshape(-1, 3) + self.offset
        forward = -self.position / np.linalg.norm(self.position)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        relative = points - self.position
        depth = relative @ forward
        focal = (height / 2) / np.tan(_VERTICAL_FOV / 2)
        column = width / 2 + focal * (relative @ right) / depth
        row = height / 2 - focal * (relative @ up) / depth
        return np.column_stack([column, row])


def frame_points(
    points: np.ndarray,
    radii: np.ndarray | None = None,
    margin: float = 0.05,
    motion: np.ndarray | None = None,
) -> CameraView:
    """A view of spheres at ``points`` (M x 3) [m] of ``radii`` (M,) [m], plus ``margin`` [m].

    Args:
        points: Centres of what must be seen [m].
        radii: Their radii [m]; None for points.
        margin: Added around everything [m].
        motion: Points that move (joint origins, paths) [m]; if they lie in a plane, the
            camera faces it. None to use ``points``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    radii = np.zeros(len(points)) if radii is None else np.asarray(radii, dtype=float)
    low = (points - radii[:, None]).min(axis=0)
    high = (points + radii[:, None]).max(axis=0)
    centre = (low + high) / 2
    radius = float((np.linalg.norm(points - centre, axis=1) + radii).max()) + margin
    moving = points if motion is None else np.asarray(motion, dtype=float).reshape(-1, 3)
    direction = _view_direction(moving - moving.mean(axis=0))
    distance = radius / np.sin(_VERTICAL_FOV / 2)  # the whole sphere fits the height
    return CameraView(offset=-centre, position=distance * direction, radius=radius)


def _view_direction(points: np.ndarray) -> np.ndarray:
    """Unit vector from the centre of the motion towards the camera."""
    spread, axes = np.linalg.eigh(points.T @ points / max(len(points), 1))
    normal = axes[:, 0]
    horizontal = np.array([normal[0], normal[1], 0.0])
    if spread[-1] > 0 and spread[0] < _PLANAR * spread[-1] and np.linalg.norm(horizontal) > 0.5:
        # Face the plane of the motion, from the side where x runs to the right.
        horizontal /= np.linalg.norm(horizontal)
        if horizontal @ np.array([0.5, -1.0, 0.0]) < 0:
            horizontal = -horizontal
        azimuth = np.arctan2(horizontal[1], horizontal[0]) + _AZIMUTH_TILT
        elevation = _ELEVATION
    else:
        azimuth, elevation = np.deg2rad(-35.0), np.deg2rad(25.0)
    return np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
