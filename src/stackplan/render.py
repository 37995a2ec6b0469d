"""Pictures of a planned tower: several views in one PNG, and a GIF of the build.

The tower is built at its planned poses in a :class:`~stackplan.physics.World` (nothing is
simulated: the picture shows what the plan says) and rendered headless with pybullet's tiny
renderer (:mod:`stackplan.physics.camera`). Every view frames the whole tower; the GIF keeps
the cameras of the finished tower so the frames do not jump as it grows. The plan's planner,
seed and object count are written into the images' metadata.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from PIL.PngImagePlugin import PngInfo

from stackplan import paramcheck
from stackplan.assets.objectdef import ObjectDef
from stackplan.errors import ParameterError
from stackplan.fileio import atomic_write_bytes
from stackplan.physics.camera import Camera, Lighting, add_floor, capture, set_color
from stackplan.physics.world import Body, World
from stackplan.planfile import Plan
from stackplan.text import plural

#: Object colours, in plan order (cycled): muted, distinguishable, print-friendly.
PALETTE: tuple[tuple[float, float, float], ...] = (
    (0.80, 0.45, 0.30),
    (0.35, 0.55, 0.75),
    (0.55, 0.70, 0.40),
    (0.85, 0.70, 0.35),
    (0.60, 0.45, 0.70),
    (0.40, 0.70, 0.70),
    (0.80, 0.50, 0.60),
    (0.60, 0.60, 0.55),
    (0.70, 0.35, 0.35),
    (0.45, 0.45, 0.70),
)
#: Side of a floor square: every picture has a 10 cm grid for scale.
FLOOR_SQUARE_M = 0.1
BACKGROUND_RGB = (255, 255, 255)
CAPTION_RGB = (30, 30, 30)


@dataclass(frozen=True)
class RenderParams:
    """How a tower is pictured.

    Attributes
    ----------
    views : int
        Number of views side by side.
    yaw_deg : float
        Heading of the first view; each next view turns ``view_step_deg`` about z.
    view_step_deg : float
    pitch_deg : float
        Elevation of every view (negative looks down).
    width, height : int
        Pixels of one view.
    fov_deg : float
        Vertical field of view.
    margin : float
        Free space around the tower (1 = the tower touches the image edges).
    shadow : bool
        Cast shadows.
    caption : bool
        Write a caption line (planner, objects, height) above the views.
    frame_ms : int
        GIF: duration of each build step.
    last_frame_ms : int
        GIF: duration of the finished tower before the animation loops.
    """

    views: int = field(default=2, metadata={"help": "number of views side by side"})
    yaw_deg: float = field(default=30.0, metadata={"help": "heading of the first view, deg"})
    view_step_deg: float = field(default=90.0, metadata={"help": "turn between views, deg"})
    pitch_deg: float = field(default=-20.0, metadata={"help": "elevation of the views, deg"})
    width: int = field(default=400, metadata={"help": "pixels of one view, across"})
    height: int = field(default=560, metadata={"help": "pixels of one view, up"})
    fov_deg: float = field(default=35.0, metadata={"help": "vertical field of view, deg"})
    margin: float = field(default=1.12, metadata={"help": "free space around the tower (>= 1)"})
    shadow: bool = field(default=True, metadata={"help": "cast shadows"})
    caption: bool = field(default=True, metadata={"help": "caption above the views"})
    frame_ms: int = field(default=600, metadata={"help": "GIF: duration of each step, ms"})
    last_frame_ms: int = field(default=2500, metadata={"help": "GIF: finished tower, ms"})

    def __post_init__(self) -> None:
        paramcheck.typed(self)
        if not (1 <= self.views <= 8):
            raise ParameterError(f"views must be in [1, 8], got {self.views}")
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ParameterError(
                f"view size must be in [16, 4096] pixels, got {self.width}x{self.height}"
            )
        if not (-89.0 <= self.pitch_deg <= 89.0):
            raise ParameterError(f"pitch_deg must be in [-89, 89], got {self.pitch_deg}")
        if not (5.0 <= self.fov_deg <= 120.0):
            raise ParameterError(f"fov_deg must be in [5, 120], got {self.fov_deg}")
        if not (1.0 <= self.margin <= 5.0):
            raise ParameterError(f"margin must be in [1, 5], got {self.margin}")
        if self.frame_ms < 20 or self.last_frame_ms < 20:
            raise ParameterError("GIF frame durations must be at least 20 ms")


def color_of(index: int) -> tuple[float, float, float, float]:
    """RGBA colour of the ``index``-th object of a tower."""
    return (*PALETTE[index % len(PALETTE)], 1.0)


def tower_bounds(world: World, bodies: Sequence[Body]) -> np.ndarray:
    """(2, 3) float: box around ``bodies`` that includes the ground below them."""
    if not bodies:
        return np.array([[-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]])
    boxes = np.array([world.aabb(b) for b in bodies])
    low, high = boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)
    low[2] = min(low[2], 0.0)
    return np.array([low, high])


def tower_cameras(bounds: np.ndarray, params: RenderParams) -> list[Camera]:
    """One framing camera per view around the box ``bounds`` ((2, 3) float)."""
    return [
        Camera.framing(
            bounds,
            yaw_deg=params.yaw_deg + i * params.view_step_deg,
            pitch_deg=params.pitch_deg,
            fov_deg=params.fov_deg,
            width=params.width,
            height=params.height,
            margin=params.margin,
        )
        for i in range(params.views)
    ]


def build_scene(world: World, plan: Plan, objects: Sequence[ObjectDef]) -> list[Body]:
    """Add the plan's objects at their planned poses, each in its palette colour."""
    if len(objects) != plan.count:
        steps, given = plural(plan.count, "step"), plural(len(objects), "object")
        raise ParameterError(f"the plan has {steps} but {given} given")
    bodies = []
    for index, (placement, obj) in enumerate(zip(plan.placements, objects, strict=True)):
        body = world.add(obj, definition="convex", pose=placement.pose)
        set_color(world, body, color_of(index))
        bodies.append(body)
    bounds = tower_bounds(world, bodies)
    reach = float(np.max(np.abs(bounds[:, :2])) + np.max(bounds[1] - bounds[0]))
    half_size = FLOOR_SQUARE_M * max(10, min(120, math.ceil(3 * reach / FLOOR_SQUARE_M)))
    add_floor(world, half_size_m=half_size, square_m=FLOOR_SQUARE_M)
    return bodies


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # pragma: no cover - Pillow < 10.1 has one bitmap size
        return ImageFont.load_default()


def compose(views: Sequence[np.ndarray], caption: str | None = None) -> np.ndarray:
    """Put equal-sized views ((h, w, 3) uint8 each) side by side under an optional caption.

    Returns
    -------
    (H, W, 3) uint8
    """
    if not views:
        raise ParameterError("nothing to compose: no views")
    height, width = views[0].shape[:2]
    gap = max(4, width // 80)
    strip = 0
    font = None
    if caption:
        font = _font(max(12, min(28, height // 28)))
        strip = int(font.size * 1.8) if hasattr(font, "size") else 24
    canvas = Image.new(
        "RGB", (len(views) * width + (len(views) - 1) * gap, height + strip), BACKGROUND_RGB
    )
    for i, view in enumerate(views):
        canvas.paste(Image.fromarray(view), (i * (width + gap), strip))
    if caption and font is not None:
        ImageDraw.Draw(canvas).text((gap * 2, strip * 0.2), caption, fill=CAPTION_RGB, font=font)
    return np.asarray(canvas)


def caption_of(plan: Plan, *, step: int | None = None) -> str:
    """One line about the plan (or about build step ``step``, 1-based)."""
    if step is not None and plan.count:
        placement = plan.placements[step - 1]
        return f"step {step}/{plan.count}: {placement.object_id}"
    return (
        f"{plan.planner} · {plan.count} object{'s' if plan.count != 1 else ''} · "
        f"height {plan.height_m:.3f} m · seed {plan.seed}"
    )


def _lighting(params: RenderParams) -> Lighting:
    return Lighting(shadow=params.shadow)


def render_plan(
    plan: Plan, objects: Sequence[ObjectDef], params: RenderParams | None = None
) -> np.ndarray:
    """The planned tower from ``params.views`` views, side by side.

    Returns
    -------
    (H, W, 3) uint8
    """
    params = params or RenderParams()
    with World() as world:
        bodies = build_scene(world, plan, objects)
        cameras = tower_cameras(tower_bounds(world, bodies), params)
        views = [capture(world, c, lighting=_lighting(params)).rgb for c in cameras]
    return compose(views, caption_of(plan) if params.caption else None)


def render_build(
    plan: Plan, objects: Sequence[ObjectDef], params: RenderParams | None = None
) -> list[np.ndarray]:
    """One image per build step: the first k objects of the tower, k = 1 .. count.

    The cameras frame the finished tower, so the frames line up. A plan without steps gives a
    single frame of the empty ground.
    """
    params = params or RenderParams()
    with World() as world:
        bodies = build_scene(world, plan, objects)
        cameras = tower_cameras(tower_bounds(world, bodies), params)
        # hide every object under the ground, then bring them back one by one
        for body in bodies:
            world.set_pose(body, world.pose(body).translated([0.0, 0.0, -100.0]))
        frames = []
        for step, (body, placement) in enumerate(zip(bodies, plan.placements, strict=True), 1):
            world.set_pose(body, placement.pose)
            views = [capture(world, c, lighting=_lighting(params)).rgb for c in cameras]
            frames.append(compose(views, caption_of(plan, step=step) if params.caption else None))
        if not frames:
            views = [capture(world, c, lighting=_lighting(params)).rgb for c in cameras]
            frames.append(compose(views, caption_of(plan) if params.caption else None))
    return frames


def plan_metadata(plan: Plan, params: RenderParams) -> dict[str, Any]:
    """What the images record about their origin (JSON-serialisable)."""
    return {
        "planner": plan.planner,
        "seed": plan.seed,
        "count": plan.count,
        "height_m": plan.height_m,
        "objects": list(plan.object_ids),
        "manifest_sha256": plan.manifest_sha256,
        "render": {k: getattr(params, k) for k in params.__dataclass_fields__},
    }


def png_bytes(image: np.ndarray, *, metadata: Mapping[str, Any] | None = None) -> bytes:
    """Encode an (H, W, 3) uint8 image as PNG, with ``metadata`` in a ``stackplan`` text chunk."""
    info = PngInfo()
    if metadata:
        info.add_text("stackplan", json.dumps(metadata, sort_keys=True))
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", pnginfo=info, optimize=True)
    return buffer.getvalue()


def gif_bytes(
    frames: Sequence[np.ndarray],
    params: RenderParams,
    *,
    metadata: Mapping[str, Any] | None = None,
) -> bytes:
    """Encode frames ((H, W, 3) uint8 each) as a looping GIF, one GIF frame per image."""
    if not frames:
        raise ParameterError("a GIF needs at least one frame")
    images = [
        Image.fromarray(f).quantize(colors=255, method=Image.Quantize.MEDIANCUT) for f in frames
    ]
    durations = [params.frame_ms] * (len(images) - 1) + [params.last_frame_ms]
    buffer = io.BytesIO()
    images[0].save(
        buffer,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=durations,
        loop=0,
        disposal=1,
        optimize=False,
        comment=json.dumps(metadata, sort_keys=True) if metadata else "",
    )
    return buffer.getvalue()


def write_png(path: str | Path, image: np.ndarray, **kwargs: Any) -> Path:
    """Write ``image`` as a PNG atomically."""
    return atomic_write_bytes(path, png_bytes(image, **kwargs))


def write_gif(
    path: str | Path, frames: Sequence[np.ndarray], params: RenderParams, **kwargs
) -> Path:
    """Write ``frames`` as a GIF atomically."""
    return atomic_write_bytes(path, gif_bytes(frames, params, **kwargs))
