"""Each term of the stability cost, measured in physics where it comes from physics."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from stackplan.errors import ParameterError
from stackplan.planning.candidates import tilt_to
from stackplan.planning.release import TowerSim
from stackplan.planning.resting import SurfacePatch, top_patch
from stackplan.planning.stability import (
    StabilityTerms,
    StabilityWeights,
    contact_tilt,
    cost_breakdown,
    order_share,
    stability_cost,
    substack_margins,
    top_quality,
)

GOOD = StabilityTerms(
    margin_m=0.05,
    substack_margin_m=0.05,
    tilt_rad=0.0,
    friction=0.4,
    shift_m=0.0,
    rock_rad=0.0,
    top_quality=1.0,
    order=0.0,
)


def _replace(**changes) -> StabilityTerms:
    values = GOOD.as_dict()
    values.update(changes)
    return StabilityTerms(**{k: (np.inf if v is None else v) for k, v in values.items()})


def _stack(sim: TowerSim, ids, offsets=None, rotations=None):
    """Release the objects ``ids`` one on the other (centred unless ``offsets``)."""
    state = sim.empty()
    releases = []
    for index, object_id in enumerate(ids):
        xy = [0.0, 0.0] if offsets is None else offsets[index]
        rotation = Rotation.identity() if rotations is None else rotations[index]
        pose = sim.drop_pose(state, object_id, rotation, xy)
        release = sim.release(state, object_id, pose, keep=True)
        assert release.stands, (object_id, release.reason)
        releases.append(release)
        state = release.state
    return state, releases


@pytest.fixture
def boxes(make_set):
    return make_set(
        {
            "big": trimesh.creation.box([0.24, 0.24, 0.04]),
            "mid": trimesh.creation.box([0.16, 0.14, 0.04]),
            "small": trimesh.creation.box([0.1, 0.08, 0.04]),
        }
    )


def test_good_terms_cost_nothing_and_every_weight_counts():
    weights = StabilityWeights()
    assert stability_cost(GOOD, weights) == pytest.approx(0.0)
    bad = StabilityTerms(0.0, 0.0, np.radians(20), 0.4, 0.01, np.radians(30), 0.0, 1.0)
    parts = cost_breakdown(bad, weights)
    assert all(value > 0 for value in parts.values()), parts
    for name in parts:
        silenced = StabilityWeights(**{name: 0.0})
        assert cost_breakdown(bad, silenced)[name] == 0.0


def test_margin_term_measured_on_a_box_stack(boxes):
    with TowerSim(list(boxes)) as sim:
        state, _ = _stack(sim, ["big", "mid"])
        masses = sim.masses(state.object_ids)
        coms = np.array([p.position[:2] for p in state.poses])
        centred = substack_margins(masses, coms, state.interfaces)[-1]
        # the support of the 16 x 14 cm box is its own footprint: margin 7 cm
        assert centred == pytest.approx(0.07, abs=0.002)
        shifted_state, _ = _stack(sim, ["big", "mid"], offsets=[[0, 0], [0.05, 0.0]])
        coms = np.array([p.position[:2] for p in shifted_state.poses])
        shifted = substack_margins(masses, coms, shifted_state.interfaces)[-1]
        # 5 cm off-centre on a 24 cm box: its right edge is 3 cm from the support's edge
        assert shifted == pytest.approx(0.07, abs=0.0025)  # 2 mm contact grid
        margins = substack_margins(masses, coms, shifted_state.interfaces)
        assert margins[0] < 0.12 - 0.01  # the pair's centre of mass moved toward the edge
    worse = stability_cost(_replace(margin_m=0.002), StabilityWeights())
    assert worse > stability_cost(_replace(margin_m=0.008), StabilityWeights()) > 0


def test_substack_margin_falls_when_weight_goes_over_an_edge(boxes):
    with TowerSim(list(boxes)) as sim:
        state, _ = _stack(sim, ["big", "mid", "small"], offsets=[[0, 0], [0.06, 0], [0.06, 0]])
        over, _ = _stack(sim, ["big", "mid", "small"], offsets=[[0, 0], [0.06, 0], [0.1, 0]])
        masses = sim.masses(state.object_ids)

        def lowest_margins(s):
            coms = np.array([p.position[:2] for p in s.poses])
            return substack_margins(masses, coms, s.interfaces)

        # the mid box's interface carries mid + small; shifting small outward lowers it
        assert lowest_margins(over)[1] < lowest_margins(state)[1] - 0.01


def test_tilt_of_contact_normals(make_set):
    drop = 0.3 * np.tan(np.radians(8.0))
    ramp = np.array(
        [
            *[[x, y, 0.0] for x in (0.0, 0.3) for y in (0.0, 0.3)],
            *[[0.0, y, 0.06] for y in (0.0, 0.3)],
            *[[0.3, y, 0.06 - drop] for y in (0.0, 0.3)],
        ]
    )
    objects = make_set(
        {
            "ramp": trimesh.convex.convex_hull(ramp),
            "block": trimesh.creation.box([0.06, 0.06, 0.03]),
        }
    )
    with TowerSim(list(objects)) as sim:
        state, _ = _stack(sim, ["ramp"])
        assert np.degrees(state.top.tilt_rad) == pytest.approx(8.0, abs=0.5)
        pose = sim.drop_pose(state, "block", tilt_to(state.top.normal), state.top.centroid_xy)
        release = sim.release(state, "block", pose, keep=False)
        assert release.stands, release.reason
        assert np.degrees(contact_tilt(release.normals, release.forces)) == pytest.approx(8, abs=1)
    flat = contact_tilt(np.array([[0, 0, 1.0]]), np.array([1.0]))
    assert flat == 0.0
    weights = StabilityWeights()
    assert (
        cost_breakdown(_replace(tilt_rad=np.radians(15)), weights)["tilt"]
        > cost_breakdown(_replace(tilt_rad=np.radians(5)), weights)["tilt"]
    )


def test_rock_term_is_the_rotation_while_settling(boxes):
    with TowerSim(list(boxes)) as sim:
        state, _ = _stack(sim, ["big"])
        tipped = Rotation.from_rotvec([np.radians(4.0), 0.0, 0.0])
        pose = sim.drop_pose(state, "mid", tipped, [0.0, 0.0])
        release = sim.release(state, "mid", pose, keep=False)
        assert release.stands
        # it falls flat: it turns by the 4 degrees it was released with
        assert np.degrees(release.rock_rad) == pytest.approx(4.0, abs=0.5)
        flat = sim.drop_pose(state, "mid", Rotation.identity(), [0, 0])
        level = sim.release(state, "mid", flat, keep=False)
        assert np.degrees(level.rock_rad) < 0.2


def test_shift_term_reports_the_tower_moving(boxes):
    with TowerSim(list(boxes)) as sim:
        _, releases = _stack(sim, ["big", "mid"])
        assert releases[1].shift_m < 0.0005  # a centred box barely moves the one below
    weights = StabilityWeights()
    assert cost_breakdown(_replace(shift_m=0.001), weights)["shift"] == pytest.approx(
        0.5 * weights.shift
    )
    assert cost_breakdown(_replace(shift_m=0.05), weights)["shift"] == pytest.approx(weights.shift)


def test_top_quality_of_level_tilted_and_pointed_tops():
    weights = StabilityWeights()
    box = trimesh.creation.box([0.2, 0.2, 0.05])
    assert top_quality(top_patch(box.vertices), weights) == pytest.approx(1.0)
    # tilted half way to the friction-limited 10 degrees: half as good
    box.apply_transform(trimesh.transformations.rotation_matrix(np.radians(5.0), [1, 0, 0]))
    assert top_quality(top_patch(box.vertices), weights) == pytest.approx(0.5, abs=0.01)
    point = SurfacePatch(np.zeros((1, 2)), np.array([0, 0, 1.0]), 0.1, 0.0, np.pi / 2)
    assert top_quality(point, weights) == 0.0
    small = trimesh.creation.box([0.03, 0.03, 0.05])
    assert top_quality(top_patch(small.vertices), weights) == pytest.approx(0.5, abs=0.01)


def test_order_share_prefers_large_stones_low():
    assert order_share(3.0, [1.0, 2.0]) == 0.0
    assert order_share(1.0, [2.0, 3.0]) == 1.0
    assert order_share(2.0, [1.0, 3.0]) == 0.5
    assert order_share(2.0, []) == 0.0


def test_weights_are_checked():
    with pytest.raises(ParameterError, match="margin"):
        StabilityWeights(margin=-1.0)
    with pytest.raises(ParameterError, match="margin_scale_m"):
        StabilityWeights(margin_scale_m=0.0)
