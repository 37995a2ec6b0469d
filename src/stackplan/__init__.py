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

#: The libraries whose versions shape what preprocessing and planning produce: CoACD's parts,
#: for one, move with the last digits of its input, so a scan preprocessed beside other
#: versions of these can give other objects, and so other plans.
LIBRARIES = ("numpy", "scipy", "trimesh", "coacd", "pybullet")


def library_versions() -> dict[str, str]:
    """The installed version of each of :data:`LIBRARIES` (``"not installed"`` if absent)."""
    found = {}
    for name in LIBRARIES:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "not installed"
    return found


__all__ = ["LIBRARIES", "__version__", "library_versions"]
