import itertools
import json

import numpy as np
import pytest
from PIL import Image

from stackplan.errors import ParameterError
from stackplan.render import (
    RenderParams,
    plan_metadata,
    render_build,
    render_plan,
    write_gif,
    write_png,
)

SMALL = RenderParams(width=96, height=128, shadow=False)


def colourful(pixels: np.ndarray) -> np.ndarray:
    """Pixels that are clearly coloured: the floor and background are grey, objects are not."""
    pixels = pixels.astype(int)
    return (pixels.max(axis=-1) - pixels.min(axis=-1)) > 40


def views_of(image: np.ndarray, params: RenderParams) -> list[np.ndarray]:
    """Cut a composed image back into its views (they sit at the bottom, side by side)."""
    gap = (image.shape[1] - params.views * params.width) // max(1, params.views - 1)
    return [
        image[-params.height :, i * (params.width + gap) : i * (params.width + gap) + params.width]
        for i in range(params.views)
    ]


def test_the_png_shows_the_tower_in_every_view(tmp_path, box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.01, 0.02])
    objects = [box_set.get(i) for i in plan.object_ids]
    image = render_plan(plan, objects, SMALL)
    assert image.dtype == np.uint8 and image.shape[2] == 3
    assert image.shape[0] > SMALL.height  # the caption strip above the views
    assert 2 * SMALL.width < image.shape[1] < 2 * SMALL.width + 20  # two views and a gap
    for view in views_of(image, SMALL):
        share = colourful(view).mean()
        assert 0.05 < share < 0.8  # the tower is there, framed, not filling everything
    path = write_png(tmp_path / "tower.png", image, metadata=plan_metadata(plan, SMALL))
    with Image.open(path) as png:
        assert png.format == "PNG"
        assert np.array_equal(np.asarray(png.convert("RGB")), image)
        meta = json.loads(png.text["stackplan"])
    assert meta["seed"] == plan.seed and meta["objects"] == list(plan.object_ids)


def test_an_empty_scene_has_no_coloured_pixels(box_set, make_plan):
    image = render_plan(make_plan(box_set, []), [], SMALL)
    assert colourful(image).mean() == 0.0


def test_views_differ_and_count_follows_the_parameters(box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.03])  # an offset tower looks different from each side
    objects = [box_set.get(i) for i in plan.object_ids]
    params = RenderParams(width=64, height=80, views=3, shadow=False, caption=False)
    image = render_plan(plan, objects, params)
    assert image.shape[0] == 80
    first, second, _ = views_of(image, params)
    assert not np.array_equal(first, second)


def test_the_gif_has_one_frame_per_object_and_the_tower_grows(tmp_path, box_set, box_stack_plan):
    plan = box_stack_plan([0.0, 0.0, 0.0, 0.0])
    objects = [box_set.get(i) for i in plan.object_ids]
    frames = render_build(plan, objects, SMALL)
    assert len(frames) == plan.count
    shares = [colourful(f).mean() for f in frames]
    assert all(a < b for a, b in itertools.pairwise(shares))
    path = write_gif(tmp_path / "build.gif", frames, SMALL)
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == plan.count
        assert gif.info["loop"] == 0


def test_bad_render_parameters_are_rejected():
    with pytest.raises(ParameterError, match="views must be in"):
        RenderParams(views=0)
    with pytest.raises(ParameterError, match="view size"):
        RenderParams(width=4)
    with pytest.raises(ParameterError, match="margin"):
        RenderParams(margin=0.5)
