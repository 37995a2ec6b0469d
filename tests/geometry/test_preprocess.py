"""The whole pipeline: primitives with analytic answers, generated rocks as meshes and as
point clouds, folders of single-object files, URDFs loaded back into pybullet, the cache and
atomic output."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh

from stackplan.assets import load_object_set
from stackplan.errors import GeometryError
from stackplan.fileio import sha256_file
from stackplan.geometry.decompose import DecompositionParams
from stackplan.geometry.objectfiles import NOT_LARGEST
from stackplan.geometry.rocks import SceneParams, make_scene, scene_file_bytes
from stackplan.geometry.scanio import obj_text, ply_bytes
from stackplan.physics import World
from stackplan.preprocess import PreprocessParams, preprocess_scan

FAST = PreprocessParams(
    decomposition=DecompositionParams(
        coacd_fine_threshold=0.06,
        coacd_mcts_iterations=20,
        coacd_resolution=800,
        coacd_preprocess_resolution=30,
    )
)
# volumes only: one convex part per definition, the cheapest CoACD run
CHEAP = PreprocessParams(
    decomposition=DecompositionParams(
        coacd_fine_threshold=0.3, coacd_mcts_iterations=10, coacd_resolution=500
    )
)
DENSITY = 2650.0


def _primitives():
    """(mesh, analytic volume, centre) for two boxes, two spheres and a torus, apart."""
    items = []
    box = trimesh.creation.box([0.1, 0.06, 0.04])
    box.apply_translation([0.0, 0.0, 0.02])
    items.append((box, 0.1 * 0.06 * 0.04, [0.0, 0.0, 0.02]))
    tall = trimesh.creation.box([0.05, 0.05, 0.12])
    tall.apply_transform(trimesh.transformations.rotation_matrix(0.4, [0, 0, 1]))
    tall.apply_translation([0.3, 0.0, 0.06])
    items.append((tall, 0.05 * 0.05 * 0.12, [0.3, 0.0, 0.06]))
    for x, r in ((0.0, 0.04), (0.3, 0.025)):
        sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
        sphere.apply_translation([x, 0.3, r])
        items.append((sphere, 4 / 3 * np.pi * r**3, [x, 0.3, r]))
    torus = trimesh.creation.torus(0.06, 0.02, major_sections=96, minor_sections=48)
    torus.apply_translation([0.15, 0.6, 0.02])
    items.append((torus, 2 * np.pi**2 * 0.06 * 0.02**2, [0.15, 0.6, 0.02]))
    return items


def _write(path, meshes):
    scene = trimesh.util.concatenate(meshes)
    path.write_text(obj_text(scene.vertices, scene.faces))
    return path


def _match(objects, centres):
    """For each expected centre, the object whose centre of mass is nearest."""
    coms = np.array([o.metadata["center_of_mass_m"] for o in objects])
    return [objects.objects[int(np.argmin(np.linalg.norm(coms - c, axis=1)))] for c in centres]


@pytest.fixture(scope="module")
def primitives_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("primitives")
    items = _primitives()
    ground = trimesh.creation.box([1.0, 1.2, 0.01])
    ground.apply_translation([0.15, 0.3, -0.005])
    scan = _write(root / "primitives.obj", [m for m, _, _ in items] + [ground])
    result = preprocess_scan(scan, root / "out", FAST, workers=2, cache_dir=root / "cache")
    return result, items, scan


def test_primitives_give_exactly_those_objects_with_analytic_mass(primitives_set):
    result, items, scan = primitives_set
    objects = result.objects
    assert len(objects) == len(items)
    assert [f.reason for f in result.dropped] == ["ground"]
    matched = _match(objects, [c for _, _, c in items])
    assert len({o.id for o in matched}) == len(items)
    for obj, (_, volume, centre) in zip(matched, items, strict=True):
        assert obj.volume_m3 == pytest.approx(volume, rel=0.01)
        assert obj.mass_kg == pytest.approx(volume * DENSITY, rel=0.01)
        com = np.array(obj.metadata["center_of_mass_m"])
        assert np.linalg.norm(com - centre) < 0.001
    meta = objects.objects[0].metadata
    assert meta["source"]["scan_sha256"] and meta["source"]["scan"] == str(scan)
    assert meta["decomposition"]["method"] == "coacd"
    assert meta["decomposition"]["full"]["parameters"]["threshold"] == 0.06
    assert meta["mass_properties_method"] == "closed-mesh"
    assert "notes" in meta
    torus = matched[-1]
    assert torus.metadata["parts"]["fine"] >= 4, "a torus needs several convex parts"


def test_every_urdf_loads_with_the_mass_and_inertia_of_object_json(primitives_set):
    objects = primitives_set[0].objects
    with World() as world:
        for obj in objects:
            for definition in ("convex", "full"):
                body = world.add(obj, definition=definition)
                info = world.client.getDynamicsInfo(body.uid, -1)
                assert info[0] == pytest.approx(obj.metadata["mass_kg"], rel=1e-6)
                assert np.allclose(info[2], obj.metadata["inertia_diagonal_kg_m2"], rtol=1e-6)
                # the collision shape spans the mesh's bounding box (object frame)
                lo, hi = np.array(world.client.getAABB(body.uid, -1))
                assert np.allclose(lo, obj.bounds_m[0], atol=0.004)
                assert np.allclose(hi, obj.bounds_m[1], atol=0.004)
                world.remove(body)


def test_torus_full_definition_has_a_hole(primitives_set):
    """pybullet collides a dynamic mesh as its hull; the fine parts must leave the hole."""
    result, items, _ = primitives_set
    torus = _match(result.objects, [items[-1][2]])[0]
    with World() as world:
        body = world.add(torus, definition="full")
        probe = world.client.createCollisionShape(4, radius=0.01)  # GEOM_SPHERE
        ball = world.client.createMultiBody(0, probe, basePosition=[0, 0, 0])
        world.client.performCollisionDetection()
        assert not world.client.getContactPoints(body.uid, ball)
        convex = world.add(torus, definition="convex", pose=None)
        world.client.performCollisionDetection()
        if torus.metadata["parts"]["convex"] == 1:
            assert world.client.getContactPoints(convex.uid, ball)


@pytest.fixture(scope="module")
def rock_scans(tmp_path_factory):
    root = tmp_path_factory.mktemp("rockscans")
    common = dict(count=4, min_size_m=0.06, max_size_m=0.15)  # slab, boulder, elongated, angular
    mesh = root / "rocks.obj"
    mesh.write_bytes(scene_file_bytes(SceneParams(**common, ground=True), seed=9, suffix=".obj"))
    cloud = root / "cloud.ply"
    cloud.write_bytes(scene_file_bytes(SceneParams(**common, points=40_000), seed=9, suffix=".ply"))
    ground_cloud = root / "ground_cloud.obj"
    ground_cloud.write_bytes(
        scene_file_bytes(SceneParams(**common, ground=True, points=80_000), seed=9, suffix=".obj")
    )
    return root, mesh, cloud, ground_cloud


def test_rock_scene_and_its_point_clouds_give_the_same_objects(rock_scans):
    root, mesh, cloud, ground_cloud = rock_scans
    kwargs = dict(workers=2, cache_dir=root / "cache")
    from_mesh = preprocess_scan(mesh, root / "m", CHEAP, **kwargs).objects
    assert len(from_mesh) == 4
    # the manifest records the versions that shaped the objects (CoACD's parts among them)
    libraries = from_mesh.manifest["libraries"]
    assert libraries["trimesh"] == trimesh.__version__
    assert libraries["coacd"] != "not installed" and set(libraries) >= {"numpy", "pybullet"}
    for scan, name in ((cloud, "c"), (ground_cloud, "g")):
        result = preprocess_scan(scan, root / name, CHEAP, **kwargs)
        assert len(result.objects) == 4, [f.to_dict() for f in result.dropped]
        assert result.objects.manifest["source"]["kind"] == "point-cloud"
        reference = {o.id: o for o in from_mesh}
        for obj in result.objects:
            com = np.array(obj.metadata["center_of_mass_m"])
            twin = _match(from_mesh, [com])[0]
            assert np.linalg.norm(np.array(twin.metadata["center_of_mass_m"]) - com) < 0.01
            assert obj.volume_m3 == pytest.approx(reference[twin.id].volume_m3, rel=0.15)
    ground = json.loads((root / "g" / "objects.json").read_text())["ground"]
    assert ground["method"] == "RANSAC plane" and abs(ground["normal"][2]) > 0.999


def test_unchanged_objects_are_reused_and_changed_parameters_recompute(tmp_path):
    scene = make_scene(np.random.default_rng(3), count=2, size_range_m=(0.06, 0.08))
    scan = _write(tmp_path / "two.obj", list(scene.rocks))
    cache = tmp_path / "cache"
    first = preprocess_scan(scan, tmp_path / "out", CHEAP, workers=1, cache_dir=cache)
    assert first.reused == ()
    again = preprocess_scan(
        scan, tmp_path / "out", CHEAP, workers=1, cache_dir=cache, overwrite=True
    )
    assert again.reused == ("obj_000", "obj_001")
    assert [o.sha256 for o in again.objects] != [] and [o.mass_kg for o in again.objects] == [
        o.mass_kg for o in first.objects
    ]
    # move one rock: only that object is decomposed again
    moved = scene.rocks[1].copy()
    moved.apply_translation([0.5, 0, 0])
    scan2 = _write(tmp_path / "moved.obj", [scene.rocks[0], moved])
    third = preprocess_scan(
        scan2, tmp_path / "out", CHEAP, workers=1, cache_dir=cache, overwrite=True
    )
    assert third.reused == ("obj_000",)
    denser = PreprocessParams(density_kg_m3=3000.0, decomposition=CHEAP.decomposition)
    fourth = preprocess_scan(
        scan, tmp_path / "out", denser, workers=1, cache_dir=cache, overwrite=True
    )
    assert fourth.reused == ()


def test_a_failed_run_leaves_the_previous_set_untouched(tmp_path):
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    scan = _write(tmp_path / "box.obj", [box])
    out = tmp_path / "out"
    preprocess_scan(scan, out, FAST, workers=1, cache_dir=tmp_path / "c")
    before = (out / "objects.json").read_bytes()
    corners = [[0.5, 0, 0], [0.6, 0, 0], [0.6, 0.1, 0], [0.5, 0.1, 0]]
    quad = trimesh.Trimesh(corners, [[0, 1, 2], [0, 2, 3]])
    bad = _write(tmp_path / "bad.obj", [box, quad])
    with pytest.raises(GeometryError, match="zero volume"):
        preprocess_scan(bad, out, FAST, workers=1, cache_dir=tmp_path / "c", overwrite=True)
    assert (out / "objects.json").read_bytes() == before
    assert load_object_set(out).ids == ("obj_000",)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_rock_set_fixture_is_five_small_loadable_rocks(rock_set):
    assert len(rock_set) == 5
    for obj in rock_set:
        assert 0.05 < np.max(obj.extents_m) < 0.13
        assert obj.metadata["mass_properties_method"] == "closed-mesh"
        assert obj.metadata["parts"]["fine"] >= obj.metadata["parts"]["convex"] >= 1
    with World() as world:
        bodies = [world.add(obj, definition="full") for obj in rock_set]
        assert len(bodies) == 5


# ----------------------------------------------------------------------------- folders


def _cm(mesh, at):
    """A copy of ``mesh`` (centimetres) moved to ``at``."""
    moved = mesh.copy()
    moved.apply_translation(at)
    return moved


@pytest.fixture(scope="module")
def stone_folder(tmp_path_factory):
    """A folder as datasets ship one: one object per file, in cm, in three formats, with a
    README and a sub-folder beside them. ``b_box`` holds a stray chip; ``c_slab`` is a flat
    slab under a small box, which a scene would split into ground and one object."""
    root = tmp_path_factory.mktemp("stones")
    folder = root / "stones"
    (folder / "extra").mkdir(parents=True)
    (folder / "README.md").write_text("ten stones\n")
    (folder / "extra" / "z_other.obj").write_text(obj_text(*_box_arrays(5.0)))
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=3.0)
    _cm(sphere, [40, 10, 3]).export(folder / "a_sphere.stl")
    box = trimesh.creation.box([10.0, 6.0, 4.0])
    chip = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    with_chip = trimesh.util.concatenate([_cm(box, [0, 0, 2]), _cm(chip, [20, 0, 1])])
    (folder / "b_box.obj").write_text(obj_text(with_chip.vertices, with_chip.faces))
    slab = trimesh.creation.box([30.0, 30.0, 1.0])
    on_top = trimesh.creation.box([5.0, 5.0, 5.0])
    scene = trimesh.util.concatenate([_cm(slab, [0, 0, 0.5]), _cm(on_top, [0, 0, 3.5])])
    (folder / "c_slab.ply").write_bytes(ply_bytes(scene.vertices, scene.faces))
    params = PreprocessParams(units="cm", decomposition=CHEAP.decomposition)
    result = preprocess_scan(folder, root / "out", params, workers=1, cache_dir=root / "cache")
    volumes = {"a_sphere": sphere.volume, "b_box": 240.0, "c_slab": 900.0}
    return result, folder, {k: v * 1e-6 for k, v in volumes.items()}, params


def _box_arrays(size):
    box = trimesh.creation.box([size] * 3)
    return box.vertices, box.faces


def test_a_folder_gives_one_object_per_file_named_by_its_stem(stone_folder):
    result, folder, volumes, _ = stone_folder
    objects = result.objects
    assert objects.ids == ("a_sphere", "b_box", "c_slab")  # README and sub-folder skipped
    for obj in objects:
        assert obj.volume_m3 == pytest.approx(volumes[obj.id], rel=1e-6)
        assert obj.mass_kg == pytest.approx(volumes[obj.id] * DENSITY, rel=1e-6)
        source = obj.metadata["source"]
        path = next(folder.glob(f"{obj.id}.*"))
        assert source["scan"] == str(path) and source["scan_sha256"] == sha256_file(path)
        assert source["units"] == "cm" and source["folder"] == str(folder)
    # no ground removal: the slab is the file's object, the box on it a dropped piece
    assert sorted(objects.get("c_slab").extents_m) == pytest.approx([0.01, 0.3, 0.3])
    manifest = objects.manifest
    assert manifest["source"]["folder"] == str(folder) and manifest["source"]["files"] == 3
    assert manifest["ground"] is None


def test_the_smaller_pieces_of_a_file_are_dropped_and_listed(stone_folder):
    result, folder, _, _ = stone_folder
    dropped = {Path(f.source).name: f for f in result.dropped}
    assert sorted(dropped) == ["b_box.obj", "c_slab.ply"]
    assert dropped["b_box.obj"].size_m == pytest.approx(0.02, rel=0.01)
    assert dropped["c_slab.ply"].size_m == pytest.approx(0.05)
    listed = result.objects.manifest["dropped"]
    assert [(d["source"], d["reason"]) for d in listed] == [
        (str(folder / "b_box.obj"), NOT_LARGEST),
        (str(folder / "c_slab.ply"), NOT_LARGEST),
    ]
    notes = result.objects.get("b_box").metadata["notes"]
    assert notes[0] == "1 smaller pieces of the file dropped (largest 2.0 cm across)"
    assert result.objects.get("a_sphere").metadata["notes"] == []


def test_a_folder_is_cached_per_file_and_hashed_by_content(stone_folder, tmp_path):
    result, folder, _, params = stone_folder
    cache = result.root.parent / "cache"
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    again = preprocess_scan(copy, tmp_path / "out", params, workers=1, cache_dir=cache)
    assert again.reused == ("a_sphere", "b_box", "c_slab")
    same = again.objects.manifest["source"]["folder_sha256"]
    assert same == result.objects.manifest["source"]["folder_sha256"]
    # a changed file is processed again, the others are not; the folder's hash changes
    bigger = trimesh.creation.box([12.0, 6.0, 4.0])
    (copy / "b_box.obj").write_text(obj_text(bigger.vertices, bigger.faces))
    third = preprocess_scan(
        copy, tmp_path / "out", params, workers=1, cache_dir=cache, overwrite=True
    )
    assert third.reused == ("a_sphere", "c_slab")
    assert third.objects.get("b_box").volume_m3 == pytest.approx(288e-6)
    assert third.objects.manifest["source"]["folder_sha256"] != same


def test_demo_objects_preprocess_a_folder_once_keyed_by_its_content(monkeypatch, tmp_path):
    import stackplan.preprocess as pre

    folder = tmp_path / "stones"
    folder.mkdir()
    for name, size in (("s1", 6.0), ("s2", 8.0)):
        (folder / f"{name}.obj").write_text(obj_text(*_box_arrays(size)))
    monkeypatch.setattr(pre, "demo_stones_path", lambda: folder)
    monkeypatch.setattr(
        pre, "demo_params", lambda: PreprocessParams(units="cm", decomposition=CHEAP.decomposition)
    )
    first = pre.demo_objects(tmp_path / "cache", workers=1)
    assert load_object_set(first).ids == ("s1", "s2")
    assert first.parent == tmp_path / "cache" / "demo"

    def no_second_run(*args, **kwargs):
        raise AssertionError("the demo set was preprocessed again")

    monkeypatch.setattr(pre, "preprocess_scan", no_second_run)
    assert pre.demo_objects(tmp_path / "cache", workers=1) == first
    (folder / "s3.obj").write_text(obj_text(*_box_arrays(7.0)))
    with pytest.raises(AssertionError, match="preprocessed again"):
        pre.demo_objects(tmp_path / "cache", workers=1)


def test_the_shipped_demo_stones_are_ten_real_stones_in_centimetres():
    from stackplan.preprocess import demo_params, demo_stones_path, read_folder_input

    folder = demo_stones_path()
    assert (folder / "LICENSE-StonePacking-3D").is_file()
    readme = (folder / "README.md").read_text()
    assert "Qianqing Wang" in readme and "329 (2025) 119695" in readme
    found = read_folder_input(folder, demo_params())
    assert len(found.objects) == 10 and found.dropped == []
    sizes = [float(np.max(o.item.extents)) for o in found.objects]
    volumes = [o.item.volume for o in found.objects]
    assert 0.12 < min(sizes) and max(sizes) < 0.4  # 14 to 35 cm: read in cm, not m
    assert max(volumes) > 10 * min(volumes)  # a spread of sizes
