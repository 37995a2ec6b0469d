import json

import numpy as np
import pytest
import trimesh

from stackplan.assets import load_object, load_object_set
from stackplan.errors import InputFileError


def test_box_definition_has_analytic_mass_and_inertia(make_set):
    objects = make_set({"b": trimesh.creation.box([0.2, 0.1, 0.05])})
    box = objects.get("b")
    mass = 0.2 * 0.1 * 0.05 * 2650.0
    assert box.mass_kg == pytest.approx(mass, rel=1e-9)
    expected = sorted(mass / 12.0 * np.array([0.1**2 + 0.05**2, 0.2**2 + 0.05**2, 0.2**2 + 0.1**2]))
    assert np.allclose(box.inertia_diagonal_kg_m2, expected, rtol=1e-9)
    assert np.allclose(sorted(box.extents_m), [0.05, 0.1, 0.2])
    assert np.allclose(box.bounds_m.sum(axis=0), 0.0, atol=1e-12)  # centred on the COM


def test_missing_manifest_names_the_file(tmp_path):
    with pytest.raises(InputFileError, match=r"objects.json: objects manifest not found"):
        load_object_set(tmp_path)


def test_malformed_object_json_names_the_key(make_set):
    objects = make_set({"b": trimesh.creation.box([0.1, 0.1, 0.1])})
    path = objects.get("b").folder / "object.json"
    data = json.loads(path.read_text())
    data["mass_kg"] = -1
    path.write_text(json.dumps(data))
    with pytest.raises(InputFileError, match=r"object.json: mass_kg must be positive"):
        load_object(path.parent)
