"""Synthetic rocks and synthetic scans, because real scans cannot ship with the package.

A rock is a star-shaped, non-convex closed mesh: an icosphere whose radius varies smoothly with
direction (random bumps and dents), stretched into an ellipsoid whose axes depend on the kind
(flat slab, rounded boulder, elongated stone, angular stone), then cut by random planes
into flat fracture faces, as broken rock is: every rock gets a few, slabs are split along two
nearly parallel bedding planes, angular stones get many. Star-shaped surfaces stay free of
self-intersections under these operations, so every rock is watertight and consistently
wound.

A scene places rocks apart on the ground (each lying on its flattest side), optionally on a
ground slab, and can be turned into a point cloud with sensor-like noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np
import trimesh

from stackplan import paramcheck
from stackplan.errors import ParameterError

RockKind = Literal["slab", "boulder", "elongated", "angular"]
ROCK_KINDS: tuple[str, ...] = ("slab", "boulder", "elongated", "angular")

# Ellipsoid axis ratios (largest = 1) drawn uniformly from these ranges, per kind.
_AXES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    # (middle axis range, smallest axis range)
    "slab": ((0.6, 0.95), (0.22, 0.35)),
    "boulder": ((0.75, 0.95), (0.6, 0.85)),
    "elongated": ((0.35, 0.55), (0.28, 0.45)),
    "angular": ((0.55, 0.9), (0.4, 0.7)),
}


@dataclass(frozen=True)
class RockParams:
    """Shape of generated rocks.

    Attributes
    ----------
    subdivisions : int
        Icosphere subdivisions (3 gives 1280 triangles per rock).
    bumps : int
        Number of smooth radial bumps and dents per rock.
    bump_amplitude : float
        Largest relative radial change of one bump (0.25 = 25 % of the radius).
    facets : int
        Number of extra flat cuts of an angular stone.
    fractures : int
        Number of flat fracture faces cut into every rock, of any kind. Field stones and
        quarried rock break along planes; without such faces every rock is a smooth blob that
        nothing stands on.
    bedding : bool
        Cut a slab's two broad sides along nearly parallel bedding planes (tilted up to 6
        degrees), as sedimentary slabs split.
    """

    subdivisions: int = field(default=3, metadata={"help": "icosphere subdivisions per rock"})
    bumps: int = field(default=7, metadata={"help": "smooth bumps and dents per rock"})
    bump_amplitude: float = field(
        default=0.3, metadata={"help": "largest relative radial change of a bump"}
    )
    facets: int = field(default=7, metadata={"help": "extra flat cuts of an angular stone"})
    fractures: int = field(default=3, metadata={"help": "flat fracture faces on every rock"})
    bedding: bool = field(
        default=True, metadata={"help": "cut slabs along two nearly parallel bedding planes"}
    )

    def __post_init__(self) -> None:
        paramcheck.typed(self)
        if not 1 <= self.subdivisions <= 6:
            raise ParameterError(f"subdivisions must be in 1..6, got {self.subdivisions}")
        if self.bumps < 0 or self.facets < 0 or self.fractures < 0:
            raise ParameterError("bumps, facets and fractures must be non-negative")
        if not 0.0 <= self.bump_amplitude < 0.5:
            raise ParameterError(f"bump_amplitude must be in [0, 0.5), got {self.bump_amplitude}")


def make_rock(
    rng: np.random.Generator,
    *,
    kind: str,
    size_m: float,
    params: RockParams = RockParams(),
) -> trimesh.Trimesh:
    """Generate one closed, non-convex rock mesh.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random choice.
    kind : {"slab", "boulder", "elongated", "angular"}
    size_m : float
        Largest extent of the rock's bounding box, metres.
    params : RockParams

    Returns
    -------
    trimesh.Trimesh
        Watertight mesh centred near the origin, axes in arbitrary order.
    """
    if kind not in ROCK_KINDS:
        raise ParameterError(f"rock kind must be one of {', '.join(ROCK_KINDS)}, got {kind!r}")
    if not np.isfinite(size_m) or size_m <= 0:
        raise ParameterError(f"rock size must be positive, got {size_m!r}")
    sphere = trimesh.creation.icosphere(subdivisions=params.subdivisions)
    directions = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    radius = np.ones(len(directions))
    # smooth bumps (positive) and dents (negative): von Mises-like lobes on the sphere
    for index in range(params.bumps):
        centre = rng.normal(size=3)
        centre /= np.linalg.norm(centre)
        dent = index % 2 == 0
        sharpness = rng.uniform(5.0, 16.0) if dent else rng.uniform(3.0, 8.0)
        amplitude = (-1.0 if dent else 0.6) * rng.uniform(0.5, 1.0) * params.bump_amplitude
        radius += amplitude * np.exp(sharpness * (directions @ centre - 1.0))
    # fine roughness
    for _ in range(3):
        freq = rng.normal(size=3) * 4.0
        radius += 0.015 * np.sin(directions @ freq + rng.uniform(0, 2 * np.pi))
    radius = np.clip(radius, 0.35, None)
    middle, small = (rng.uniform(*r) for r in _AXES[kind])
    axes = np.array([1.0, middle, small])
    points = directions * radius[:, None] * axes
    cuts: list[tuple[np.ndarray, float]] = []  # (unit normal, fraction of the support)
    if kind == "slab" and params.bedding:
        for side in (1.0, -1.0):
            tilt = np.deg2rad(rng.uniform(0.0, 6.0))
            heading = rng.uniform(0.0, 2.0 * np.pi)
            normal = np.array(
                [
                    np.sin(tilt) * np.cos(heading),
                    np.sin(tilt) * np.sin(heading),
                    side * np.cos(tilt),
                ]
            )
            cuts.append((normal, rng.uniform(0.72, 0.88)))
    extra = params.facets if kind == "angular" else 0
    for index in range(params.fractures + extra):
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        deep = index < params.fractures  # fractures cut deeper than an angular stone's facets
        cuts.append((normal, rng.uniform(0.66, 0.88) if deep else rng.uniform(0.72, 0.9)))
    for normal, fraction in cuts:
        # a flat face: project every vertex beyond the plane back onto it along its ray
        # (the surface is star-shaped about the origin, so it stays free of self-intersections)
        along = points @ normal
        offset = float(np.max(along)) * fraction
        beyond = along > offset
        points[beyond] *= (offset / along[beyond])[:, None]
    rock = trimesh.Trimesh(points, sphere.faces, process=True)
    extent = float(np.max(rock.extents))
    rock.apply_scale(size_m / extent)
    rock.apply_translation(-rock.center_mass)
    trimesh.repair.fix_normals(rock)
    return rock


def rest_on_ground(mesh: trimesh.Trimesh, rng: np.random.Generator) -> trimesh.Trimesh:
    """Turn a mesh so its smallest principal axis is vertical, yaw it at random, lift it so its
    lowest point touches z = 0, and centre it on the z axis."""
    _, axes = np.linalg.eigh(np.cov(mesh.vertices.T))
    # eigh sorts ascending: the first column is the direction of least spread
    frame = np.column_stack([axes[:, 2], axes[:, 1], axes[:, 0]])
    if np.linalg.det(frame) < 0:
        frame[:, 0] *= -1.0
    transform = np.eye(4)
    transform[:3, :3] = frame.T
    moved = mesh.copy()
    moved.apply_transform(transform)
    yaw = trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * np.pi), [0, 0, 1])
    moved.apply_transform(yaw)
    centre = moved.bounds.mean(axis=0)
    moved.apply_translation([-centre[0], -centre[1], -moved.bounds[0, 2]])
    return moved


@dataclass(frozen=True)
class RockScene:
    """Rocks lying apart on the ground, and optionally the ground itself.

    Attributes
    ----------
    rocks : tuple of trimesh.Trimesh
        Each rock in the scene frame (z up, ground at z = 0).
    kinds : tuple of str
        The kind of each rock.
    ground : trimesh.Trimesh or None
        A thin slab whose top face is z = 0, or None.
    """

    rocks: tuple[trimesh.Trimesh, ...]
    kinds: tuple[str, ...]
    ground: trimesh.Trimesh | None

    def mesh(self) -> trimesh.Trimesh:
        """All rocks (and the ground) in one mesh."""
        parts = list(self.rocks) + ([self.ground] if self.ground is not None else [])
        return trimesh.util.concatenate(parts)


def make_scene(
    rng: np.random.Generator,
    *,
    count: int,
    ground: bool = False,
    size_range_m: tuple[float, float] = (0.05, 0.30),
    kinds: Sequence[str] = ROCK_KINDS,
    gap_m: float = 0.03,
    params: RockParams = RockParams(),
) -> RockScene:
    """Generate ``count`` rocks of cycling kinds and log-uniform sizes, lying apart on z = 0.

    Rocks are placed one after another at random positions inside a square that grows with the
    rocks' total footprint, each at least ``gap_m`` from the others (footprint circles).
    """
    if count < 1:
        raise ParameterError(f"rock count must be at least 1, got {count}")
    low, high = size_range_m
    if not 0 < low <= high:
        raise ParameterError(f"size range must satisfy 0 < low <= high, got {size_range_m}")
    rocks: list[trimesh.Trimesh] = []
    chosen: list[str] = []
    order = list(kinds)
    for index in range(count):
        kind = order[index % len(order)]
        size = float(np.exp(rng.uniform(np.log(low), np.log(high))))
        rock = rest_on_ground(make_rock(rng, kind=kind, size_m=size, params=params), rng)
        # resting turns the rock: restore its largest extent to the drawn size, on z = 0
        rock.apply_scale(size / float(np.max(rock.extents)))
        rock.apply_translation([0.0, 0.0, -rock.bounds[0, 2]])
        rocks.append(rock)
        chosen.append(kind)
    radii = np.array([0.5 * np.linalg.norm(r.extents[:2]) for r in rocks])
    half = max(0.5, float(np.sqrt(np.sum((2 * radii + gap_m) ** 2))) * 0.8)
    centres: list[np.ndarray] = []
    placed: list[trimesh.Trimesh] = []
    for rock, radius in zip(rocks, radii, strict=True):
        for attempt in range(10_000):
            span = half * (1.0 + attempt / 2000.0)
            candidate = rng.uniform(-span + radius, span - radius, size=2)
            if all(
                np.linalg.norm(candidate - c) >= radius + r + gap_m
                for c, r in zip(centres, radii, strict=False)
            ):
                break
        centres.append(candidate)
        moved = rock.copy()
        moved.apply_translation([candidate[0], candidate[1], 0.0])
        placed.append(moved)
    slab = None
    if ground:
        everything = trimesh.util.concatenate(placed)
        lo, hi = everything.bounds
        margin = 0.15
        size_xy = (hi[:2] - lo[:2]) + 2 * margin
        thickness = 0.02
        slab = trimesh.creation.box([size_xy[0], size_xy[1], thickness])
        centre_xy = 0.5 * (lo[:2] + hi[:2])
        slab.apply_translation([centre_xy[0], centre_xy[1], -thickness / 2])
    return RockScene(rocks=tuple(placed), kinds=tuple(chosen), ground=slab)


def sample_scan(
    scene: RockScene,
    rng: np.random.Generator,
    *,
    points: int,
    noise_m: float = 0.0005,
    outlier_fraction: float = 0.0005,
) -> np.ndarray:
    """Sample a point cloud from a scene's surfaces, like a merged multi-view scan.

    Points are spread over all surfaces in proportion to area (the ground's top face only),
    moved by isotropic Gaussian noise of standard deviation ``noise_m``, and a fraction
    ``outlier_fraction`` of points is replaced by uniform outliers in the scene's bounding box.

    Returns
    -------
    (points, 3) float
    """
    if points < 100:
        raise ParameterError(f"a scan needs at least 100 points, got {points}")
    surfaces = list(scene.rocks)
    if scene.ground is not None:
        lo, hi = scene.ground.bounds
        top = trimesh.Trimesh(
            [[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]],
            [[0, 1, 2], [0, 2, 3]],
            process=False,
        )
        surfaces.append(top)
    areas = np.array([s.area for s in surfaces])
    counts = rng.multinomial(points, areas / areas.sum())
    clouds = [
        trimesh.sample.sample_surface(s, int(n), seed=rng)[0]
        for s, n in zip(surfaces, counts, strict=True)
        if n > 0
    ]
    cloud = np.concatenate(clouds, axis=0)
    cloud = cloud + rng.normal(scale=noise_m, size=cloud.shape)
    n_out = round(outlier_fraction * len(cloud))
    if n_out:
        lo, hi = cloud.min(axis=0), cloud.max(axis=0)
        which = rng.choice(len(cloud), size=n_out, replace=False)
        cloud[which] = rng.uniform(lo, hi, size=(n_out, 3))
    return cloud


@dataclass(frozen=True)
class SceneParams:
    """A synthetic scan: how many rocks, their sizes, the ground, points and noise."""

    count: int = field(default=10, metadata={"help": "number of rocks"})
    min_size_m: float = field(default=0.05, metadata={"help": "smallest rock extent, metres"})
    max_size_m: float = field(default=0.30, metadata={"help": "largest rock extent, metres"})
    ground: bool = field(default=False, metadata={"help": "add a ground slab (points: plane)"})
    gap_m: float = field(default=0.03, metadata={"help": "least gap between rocks, metres"})
    points: int = field(
        default=0, metadata={"help": "write this many surface points instead of a mesh (0: mesh)"}
    )
    noise_m: float = field(default=0.0005, metadata={"help": "sensor noise std of points, m"})
    outlier_fraction: float = field(
        default=0.0005, metadata={"help": "share of points replaced by outliers"}
    )
    kinds: str = field(
        default=",".join(ROCK_KINDS),
        metadata={"help": "comma-separated rock kinds, cycled (slab, boulder, elongated, angular)"},
    )

    def __post_init__(self) -> None:
        paramcheck.typed(self)
        kinds = self.kind_list()
        unknown = [k for k in kinds if k not in ROCK_KINDS]
        if not kinds or unknown:
            raise ParameterError(
                f"kinds must be a comma-separated list of {', '.join(ROCK_KINDS)}, "
                f"got {self.kinds!r}"
            )
        if self.count < 1:
            raise ParameterError(f"count must be at least 1, got {self.count}")
        if not 0 < self.min_size_m <= self.max_size_m:
            raise ParameterError("need 0 < min_size_m <= max_size_m")
        if self.points < 0 or self.noise_m < 0 or not 0 <= self.outlier_fraction < 0.5:
            raise ParameterError("points and noise_m must be >= 0, outlier_fraction in [0, 0.5)")
        if 0 < self.points < 100:
            raise ParameterError(f"a scan needs at least 100 points, got {self.points}")

    def kind_list(self) -> tuple[str, ...]:
        """The rock kinds, in the order they are cycled."""
        return tuple(k.strip() for k in str(self.kinds).split(",") if k.strip())


def scene_file_bytes(
    params: SceneParams, *, seed: int, suffix: str, rock_params: RockParams = RockParams()
) -> bytes:
    """Contents of a synthetic scan file (``.obj`` or ``.ply``): a mesh, or bare points.

    The generator, seed and parameters are written into the file's comments.
    """
    from stackplan import __version__
    from stackplan.geometry.scanio import obj_text, ply_bytes

    if suffix not in (".obj", ".ply"):
        raise ParameterError(f"scene files are .obj or .ply, got {suffix!r}")
    rng = np.random.default_rng(seed)
    scene = make_scene(
        rng,
        count=params.count,
        ground=params.ground,
        size_range_m=(params.min_size_m, params.max_size_m),
        gap_m=params.gap_m,
        kinds=params.kind_list(),
        params=rock_params,
    )
    comments = (
        f"stackplan {__version__} rocks: seed={seed}",
        "scene " + " ".join(f"{k}={v}" for k, v in asdict(params).items()),
        "rock " + " ".join(f"{k}={v}" for k, v in asdict(rock_params).items()),
        "kinds " + " ".join(scene.kinds),
        "units m",
    )
    if params.points:
        cloud = sample_scan(
            scene,
            rng,
            points=params.points,
            noise_m=params.noise_m,
            outlier_fraction=params.outlier_fraction,
        )
        vertices, faces = cloud, None
    else:
        mesh = scene.mesh()
        vertices, faces = mesh.vertices, mesh.faces
    if suffix == ".obj":
        return obj_text(vertices, faces, comments=comments).encode("utf-8")
    return ply_bytes(vertices, faces, comments=comments)
