"""Shared fixtures: tiny generated objects sets (boxes, wedges, spheres)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pytest
import trimesh

from stackplan.assets import ObjectSet, load_object_set, write_convex_set


@pytest.fixture
def make_set(tmp_path: Path) -> Callable[[Mapping[str, trimesh.Trimesh]], ObjectSet]:
    """Build an objects set from id -> convex mesh in a fresh temporary folder."""
    counter = iter(range(1000))

    def build(meshes: Mapping[str, trimesh.Trimesh], **kwargs) -> ObjectSet:
        root = tmp_path / f"set{next(counter)}"
        write_convex_set(root, meshes, **kwargs)
        return load_object_set(root)

    return build


@pytest.fixture
def box_set(make_set) -> ObjectSet:
    """Five equal 10 cm x 10 cm x 5 cm boxes."""
    return make_set({f"box{i}": trimesh.creation.box([0.1, 0.1, 0.05]) for i in range(5)})


def wedge(size: float = 0.1) -> trimesh.Trimesh:
    """A right triangular prism: a flat base, a vertical back and a slope."""
    points = np.array(
        [[0, 0, 0], [size, 0, 0], [0, 0, size], [0, size, 0], [size, size, 0], [0, size, size]],
        dtype=float,
    )
    return trimesh.convex.convex_hull(points)


@pytest.fixture(scope="session")
def rock_set(tmp_path_factory) -> ObjectSet:
    """Five small generated rocks (6 to 12 cm: slab, boulder, elongated, angular, slab),
    preprocessed once per session by the real pipeline with fast decomposition settings
    (CoACD threshold 0.05, 30 tree-search iterations); a few seconds to build."""
    from stackplan.geometry.decompose import DecompositionParams
    from stackplan.geometry.rocks import RockParams, SceneParams, scene_file_bytes
    from stackplan.preprocess import PreprocessParams, preprocess_scan

    root = tmp_path_factory.mktemp("rock_set")
    scan = root / "rocks.obj"
    scan.write_bytes(
        scene_file_bytes(
            SceneParams(count=5, min_size_m=0.06, max_size_m=0.12),
            seed=3,
            suffix=".obj",
            rock_params=RockParams(subdivisions=2),
        )
    )
    params = PreprocessParams(
        decomposition=DecompositionParams(
            coacd_fine_threshold=0.05,
            coacd_mcts_iterations=30,
            coacd_resolution=1000,
            coacd_preprocess_resolution=30,
        )
    )
    result = preprocess_scan(scan, root / "objects", params, workers=1, cache_dir=root / "cache")
    return result.objects


@pytest.fixture
def quick_contact() -> dict[str, int]:
    """Parameters of the default planner (``contact``) for a search of a second or less: one
    resting pose and two yaws per object, two finalists per layer, no confirmation."""
    return {
        "resting": 1,
        "yaws": 2,
        "finalists": 2,
        "confirm_trials": 0,
    }


@pytest.fixture
def make_plan():
    """Build a :class:`Plan` from (object id, Pose) steps that a test computed itself.

    ``make_plan(object_set, [(id, pose), ...])``; the plan records the set's root and hashes
    like a planner's plan, so it can be saved, loaded and verified.
    """
    from stackplan.planfile import Placement, Plan, Status

    def build(object_set: ObjectSet, steps, *, planner: str = "manual", seed: int = 0) -> Plan:
        placements = []
        top = 0.0
        for object_id, pose in steps:
            obj = object_set.get(object_id)
            corners = np.array(
                [
                    [x, y, z]
                    for x in obj.bounds_m[:, 0]
                    for y in obj.bounds_m[:, 1]
                    for z in obj.bounds_m[:, 2]
                ]
            )
            top = max(top, float(pose.transform_points(corners)[:, 2].max()))
            placements.append(
                Placement(object_id, pose, cost=0.0, support_area_m2=0.0, kinetic_energy_j=0.0)
            )
        return Plan(
            placements=tuple(placements),
            planner=planner,
            parameters={},
            simulation={},
            seed=seed,
            status=Status.ALL_PLACED,
            objects_root=str(object_set.root),
            manifest_sha256=object_set.manifest_sha256,
            object_hashes={o.id: o.sha256 for o in object_set},
            height_m=top,
            planning_seconds=0.0,
        )

    return build


@pytest.fixture
def box_stack_plan(box_set, make_plan):
    """``box_stack_plan([dx0, dx1, ...])``: the boxes of ``box_set`` stacked resting on each
    other, box ``i`` shifted ``dx_i`` metres along x (plan order = bottom to top)."""
    from stackplan.physics import Pose

    def build(offsets_x, **kwargs):
        steps = [
            (obj.id, Pose([dx, 0.0, 0.025 + 0.05 * i], [0.0, 0.0, 0.0, 1.0]))
            for i, (obj, dx) in enumerate(zip(box_set, offsets_x, strict=False))
        ]
        return make_plan(box_set, steps, **kwargs)

    return build


@pytest.fixture(scope="session")
def renormalised_quaternions() -> list[np.ndarray]:
    """Unit quaternions (as a Pose normalised them) that a second division by their norm moves
    in the last bits: what a plan file must read back unchanged."""
    from stackplan.physics import Pose

    found = []
    for q in np.random.default_rng(0).normal(size=(200, 4)):
        once = Pose(np.zeros(3), q).quaternion_xyzw
        if not np.array_equal(Pose(np.zeros(3), once).quaternion_xyzw, once):
            found.append(once)
    return found
