"""The SDF world and the per-object URDFs load in pybullet with the masses of object.json."""

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from stackplan.export.bundle import write_format
from stackplan.physics import Pose, SimParams


@pytest.fixture
def client():
    bullet = BulletClient(connection_mode=pybullet.DIRECT)
    yield bullet
    bullet.disconnect()


def test_the_world_loads_in_pybullet_with_masses_and_poses(tmp_path, client, rock_set, make_plan):
    rocks = list(rock_set.objects[:3])
    steps = [
        (r.id, Pose.from_euler_xyz([0.2 * i, 0.1, 0.05], [0.3 * i, -0.2, 0.5 * i]))
        for i, r in enumerate(rocks)
    ]
    plan = make_plan(rock_set, steps)
    written = write_format("sdf", tmp_path / "world.sdf", plan, rocks, simulation=SimParams())
    uids = client.loadSDF(str(written[0]))
    names = {client.getBodyInfo(u)[1].decode(): u for u in uids}
    assert set(names) == {"ground", *(r.id for r in rocks)}
    assert client.getDynamicsInfo(names["ground"], -1)[0] == 0.0
    for (object_id, pose), rock in zip(steps, rocks, strict=True):
        uid = names[object_id]
        assert client.getDynamicsInfo(uid, -1)[0] == pytest.approx(rock.mass_kg, rel=1e-9)
        position, quaternion = client.getBasePositionAndOrientation(uid)
        assert np.allclose(position, pose.position, atol=1e-9)
        assert abs(np.dot(quaternion, pose.quaternion_xyzw)) == pytest.approx(1.0, abs=1e-9)
        parts = len(rock.metadata["files"]["fine_parts"])
        assert len(client.getCollisionShapeData(uid, -1)) == parts


def test_each_urdf_loads_with_mass_inertia_and_friction(tmp_path, client, rock_set, make_plan):
    rock = rock_set.objects[0]
    plan = make_plan(rock_set, [(rock.id, Pose([0, 0, 0.1], [0, 0, 0, 1]))])
    write_format("sdf", tmp_path / "world.sdf", plan, [rock], simulation=SimParams())
    uid = client.loadURDF(
        str(tmp_path / "urdf" / f"{rock.id}.urdf"), flags=pybullet.URDF_USE_INERTIA_FROM_FILE
    )
    mass, friction, inertia = client.getDynamicsInfo(uid, -1)[:3]
    assert mass == pytest.approx(rock.mass_kg, rel=1e-9)
    assert friction == pytest.approx(rock.friction)
    assert np.allclose(inertia, rock.inertia_diagonal_kg_m2, rtol=1e-6)
