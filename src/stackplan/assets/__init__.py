"""Object definitions on disk: ``object.json``, the two URDFs per object, and the manifest.

An *objects set* is a folder written by ``stackplan preprocess``::

    DIR/objects.json            manifest: every object's id, folder and hash, the run parameters
    DIR/<id>/object.json        mass properties, bounding box, friction, decomposition metadata
    DIR/<id>/full.obj           the full surface mesh, in the object frame
    DIR/<id>/convex/*.obj       coarse convex decomposition (fast collision)  -> convex.urdf
    DIR/<id>/fine/*.obj         fine convex decomposition (precise collision) -> full.urdf
    DIR/<id>/surface.npy        surface points of the fine parts (the contact planner's heights)

The *object frame* has its origin at the centre of mass and its axes along the principal axes
of inertia, so the inertia tensor is diagonal and the URDF's inertial frame is its link frame:
a pose of a body in pybullet is the pose of the object frame.
"""

from stackplan.assets.objectdef import (
    MANIFEST_NAME,
    OBJECT_JSON_NAME,
    ObjectDef,
    ObjectSet,
    load_object,
    load_object_set,
)
from stackplan.assets.writer import (
    ObjectFiles,
    write_convex_object,
    write_convex_set,
    write_manifest,
    write_object_folder,
)

__all__ = [
    "MANIFEST_NAME",
    "OBJECT_JSON_NAME",
    "ObjectDef",
    "ObjectFiles",
    "ObjectSet",
    "load_object",
    "load_object_set",
    "write_convex_object",
    "write_convex_set",
    "write_manifest",
    "write_object_folder",
]
