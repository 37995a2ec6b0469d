"""Headless pictures of a :class:`~stackplan.physics.World` with pybullet's tiny renderer.

The tiny renderer is pybullet's CPU rasteriser: it works in DIRECT mode, needs no display and
no OpenGL, and gives the same image on every machine. A :class:`Camera` is a pinhole camera
(eye, target, up, vertical field of view); its view and projection matrices are pybullet's
(column-major 4 x 4, as ``getCameraImage`` takes them). :func:`capture` returns the colour
image, the metric depth and the segmentation mask (which body each pixel shows).
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from stackplan.errors import ParameterError
from stackplan.physics.bullet import pybullet
from stackplan.physics.world import Body, World


def _vector(values: Sequence[float], name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ParameterError(f"{name} must be 3 finite numbers, got {values!r}")
    return array


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking from ``eye`` at ``target``.

    Attributes
    ----------
    eye, target : (3,) float
        Camera position and the point it looks at, world frame, metres.
    up : (3,) float
        World direction that appears upwards in the image.
    fov_deg : float
        Vertical field of view in degrees.
    width, height : int
        Image size in pixels.
    near, far : float
        Clipping distances in metres.
    """

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray = (0.0, 0.0, 1.0)  # type: ignore[assignment]  (stored as an array)
    fov_deg: float = 35.0
    width: int = 480
    height: int = 480
    near: float = 0.01
    far: float = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "eye", _vector(self.eye, "eye"))
        object.__setattr__(self, "target", _vector(self.target, "target"))
        object.__setattr__(self, "up", _vector(self.up, "up"))
        if np.linalg.norm(self.eye - self.target) < 1e-9:
            raise ParameterError("camera eye and target must differ")
        if not (1.0 <= self.fov_deg <= 170.0):
            raise ParameterError(f"fov_deg must be in [1, 170], got {self.fov_deg}")
        if self.width < 1 or self.height < 1:
            raise ParameterError(f"image size must be positive, got {self.width}x{self.height}")
        if not (0 < self.near < self.far):
            raise ParameterError(f"need 0 < near < far, got near={self.near}, far={self.far}")

    @classmethod
    def orbit(
        cls,
        target: Sequence[float],
        *,
        distance: float,
        yaw_deg: float,
        pitch_deg: float,
        **kwargs: float,
    ) -> Camera:
        """A camera on a sphere around ``target``.

        ``yaw_deg`` turns about the world z axis (0 looks along +y, 90 along -x);
        ``pitch_deg`` below zero looks down on the target. Other keywords go to the camera.
        """
        target = _vector(target, "target")
        if distance <= 0:
            raise ParameterError(f"camera distance must be positive, got {distance}")
        yaw, pitch = np.radians(yaw_deg), np.radians(pitch_deg)
        forward = np.array(
            [-np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), np.sin(pitch)]
        )
        return cls(eye=target - distance * forward, target=target, **kwargs)

    @classmethod
    def framing(
        cls,
        bounds: np.ndarray,
        *,
        yaw_deg: float,
        pitch_deg: float,
        fov_deg: float = 35.0,
        width: int = 480,
        height: int = 480,
        margin: float = 1.1,
    ) -> Camera:
        """The closest camera on the orbit around the box ``bounds`` that sees all of it.

        ``bounds`` is (2, 3) float (min and max corners). Every corner of the box projects
        inside the image shrunk by ``margin`` (>= 1): for a corner at offset ``p`` from the
        centre, with camera axes right ``r``, up ``u`` and forward ``f``, the distance must be
        at least ``margin * |p.r| / tan(half horizontal fov) - p.f`` and the same with ``u``.
        """
        bounds = np.asarray(bounds, dtype=float)
        if bounds.shape != (2, 3) or not np.all(np.isfinite(bounds)):
            raise ParameterError(f"bounds must be finite numbers of shape (2, 3), got {bounds!r}")
        if margin < 1.0:
            raise ParameterError(f"margin must be >= 1, got {margin}")
        centre = bounds.mean(axis=0)
        half = np.maximum(0.5 * (bounds[1] - bounds[0]), 1e-3)
        probe = cls.orbit(centre, distance=1.0, yaw_deg=yaw_deg, pitch_deg=pitch_deg)
        forward = probe.target - probe.eye
        right = np.cross(forward, probe.up)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        offsets = corners * half
        tan_vertical = np.tan(np.radians(fov_deg) / 2)
        tan_horizontal = tan_vertical * width / height
        distance = float(
            np.max(
                np.maximum(
                    margin * np.abs(offsets @ right) / tan_horizontal,
                    margin * np.abs(offsets @ up) / tan_vertical,
                )
                - offsets @ forward
            )
        )
        radius = float(np.linalg.norm(half))
        distance = max(distance, 1.05 * radius)  # never inside the box
        return cls.orbit(
            centre,
            distance=distance,
            yaw_deg=yaw_deg,
            pitch_deg=pitch_deg,
            fov_deg=fov_deg,
            width=width,
            height=height,
            near=max(1e-3, 0.02 * distance),
            far=distance + 50 * radius,
        )

    @property
    def view_matrix(self) -> tuple[float, ...]:
        """16 floats, column-major: world to camera (pybullet's ``computeViewMatrix``)."""
        return tuple(
            pybullet.computeViewMatrix(self.eye.tolist(), self.target.tolist(), self.up.tolist())
        )

    @property
    def projection_matrix(self) -> tuple[float, ...]:
        """16 floats, column-major: camera to clip space (``computeProjectionMatrixFOV``)."""
        return tuple(
            pybullet.computeProjectionMatrixFOV(
                self.fov_deg, self.width / self.height, self.near, self.far
            )
        )

    def light_direction(self, *, azimuth_deg: float = 40.0, elevation_deg: float = 50.0):
        """(3,) float: direction towards a light above the camera, turned ``azimuth_deg``
        about z (so every view of an orbit is lit from the front-side, never from behind)."""
        back = self.eye - self.target
        heading = np.arctan2(back[1], back[0]) + np.radians(azimuth_deg)
        elevation = np.radians(elevation_deg)
        return np.array(
            [
                np.cos(heading) * np.cos(elevation),
                np.sin(heading) * np.cos(elevation),
                np.sin(elevation),
            ]
        )


@dataclass(frozen=True)
class Lighting:
    """Light of the tiny renderer: a directional light and its shading coefficients.

    ``direction`` is the world direction towards the light; ``None`` puts it above and to the
    side of each camera (:meth:`Camera.light_direction`).
    """

    direction: tuple[float, float, float] | None = None
    ambient: float = 0.55
    diffuse: float = 0.45
    specular: float = 0.05
    shadow: bool = True


@dataclass(frozen=True)
class Frame:
    """One captured image.

    Attributes
    ----------
    rgb : (height, width, 3) uint8
    depth_m : (height, width) float
        Distance along the optical axis in metres (``camera.far`` where nothing is seen).
    segmentation : (height, width) int
        The pybullet body id seen at each pixel, -1 for the background.
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    segmentation: np.ndarray

    def mask(self, bodies: Sequence[Body]) -> np.ndarray:
        """(height, width) bool: pixels that show one of ``bodies``."""
        return np.isin(self.segmentation, [b.uid for b in bodies])


def capture(world: World, camera: Camera, *, lighting: Lighting | None = None) -> Frame:
    """Render ``world`` through ``camera`` with the tiny renderer (headless, deterministic)."""
    lighting = lighting or Lighting()
    direction = (
        np.asarray(lighting.direction, dtype=float)
        if lighting.direction is not None
        else camera.light_direction()
    )
    width, height, rgba, depth, segmentation = world.client.getCameraImage(
        camera.width,
        camera.height,
        viewMatrix=camera.view_matrix,
        projectionMatrix=camera.projection_matrix,
        lightDirection=direction.tolist(),
        lightColor=[1.0, 1.0, 1.0],
        lightAmbientCoeff=lighting.ambient,
        lightDiffuseCoeff=lighting.diffuse,
        lightSpecularCoeff=lighting.specular,
        shadow=int(lighting.shadow),
        renderer=pybullet.ER_TINY_RENDERER,
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    z_buffer = np.asarray(depth, dtype=float).reshape(height, width)
    near, far = camera.near, camera.far
    depth_m = far * near / (far - (far - near) * z_buffer)
    return Frame(
        rgb=rgb,
        depth_m=depth_m,
        segmentation=np.asarray(segmentation, dtype=int).reshape(height, width),
    )


def set_color(world: World, body: Body, rgba: Sequence[float]) -> None:
    """Colour every visual shape of ``body`` (``rgba`` in [0, 1]); physics is unaffected."""
    color = [float(v) for v in rgba]
    if len(color) != 4 or not all(0.0 <= v <= 1.0 for v in color):
        raise ParameterError(f"rgba must be 4 numbers in [0, 1], got {rgba!r}")
    world.client.changeVisualShape(body.uid, -1, rgbaColor=color)


def add_floor(
    world: World,
    *,
    half_size_m: float = 1.0,
    square_m: float = 0.1,
    colors: tuple[Sequence[int], Sequence[int]] = ((216, 216, 222), (234, 234, 240)),
    far_rgba: Sequence[float] = (0.93, 0.93, 0.95, 1.0),
) -> int:
    """Lay a checkerboard of ``square_m`` squares (a scale in every picture) on the ground.

    The floor is a visual-only square of side ``2 * half_size_m`` centred on the origin, with
    squares aligned to the world axes; it collides with nothing, so the physics is unchanged.
    The ground plane beyond it is painted ``far_rgba``. Returns the floor's body id.
    """
    if square_m <= 0 or half_size_m < square_m:
        raise ParameterError(f"need 0 < square_m <= half_size_m, got {square_m}, {half_size_m}")
    squares = max(1, round(2 * half_size_m / square_m))
    pixels = max(1, min(16, 2048 // squares))
    index = np.arange(squares * pixels) // pixels
    odd = (index[:, None] + index[None, :]) % 2 == 1
    texture = np.where(odd[..., None], np.asarray(colors[0]), np.asarray(colors[1]))
    half = 0.5 * squares * square_m
    client = world.client
    client.changeVisualShape(
        world.ground_uid, -1, textureUniqueId=-1, rgbaColor=[float(v) for v in far_rgba]
    )
    shape = client.createVisualShape(
        pybullet.GEOM_MESH,
        vertices=[[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]],
        indices=[0, 1, 2, 0, 2, 3],
        uvs=[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        normals=[[0.0, 0.0, 1.0]] * 4,
    )
    floor = client.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=shape,
        basePosition=[0.0, 0.0, 1e-4],  # just above the plane, below any resting object
    )
    with tempfile.TemporaryDirectory(prefix="stackplan-floor-") as folder:
        path = Path(folder) / "floor.png"
        Image.fromarray(texture.astype(np.uint8)).save(path)
        client.changeVisualShape(floor, -1, textureUniqueId=client.loadTexture(str(path)))
    return floor
