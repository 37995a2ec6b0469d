"""A planned tower in other tools' formats.

* :mod:`~stackplan.export.gltf`: a glTF 2.0 scene (``.glb``) for any 3D viewer;
* :mod:`~stackplan.export.mjcf`: an MJCF scene for MuJoCo (convex parts, masses, inertias,
  friction, the ground, every body free at its target);
* :mod:`~stackplan.export.sdf`: an SDF world (one file, meshes referenced) and a URDF per
  object, for Gazebo and pybullet;
* :mod:`~stackplan.export.pickplace`: a pick-and-place sequence for a robot, in its base frame;
* :mod:`~stackplan.export.bundle`: all of them into one folder.

The builders of file contents are pure (text in, text out); only the ``write_*`` / ``export_*``
functions touch the disk, atomically. The glTF names are re-exported here.
"""

from stackplan.export.gltf import ROOT_NODE, Y_UP_FROM_Z_UP, export_tower, glb_bytes, tower_scene

__all__ = ["ROOT_NODE", "Y_UP_FROM_Z_UP", "export_tower", "glb_bytes", "tower_scene"]
