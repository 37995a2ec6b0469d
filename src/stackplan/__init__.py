"""stackplan: plan target poses for stacking irregular rigid objects into tall towers.

The package is cut by concern:

- :mod:`stackplan.geometry` -- pure mesh work (scans, splitting, mass properties, decomposition).
- :mod:`stackplan.assets` -- object definitions on disk (``object.json``, URDF, manifest).
- :mod:`stackplan.physics` -- the only place that imports pybullet
  (:class:`~stackplan.physics.World`).
- :mod:`stackplan.planning` -- pose planners and the plan file format.
- :mod:`stackplan.experiments` -- parameter sweeps, executors and reports.
- :mod:`stackplan.cli` -- the thin ``stackplan`` command line.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("stackplan")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
