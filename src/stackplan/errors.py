"""The exception hierarchy every user-facing error goes through.

Every error a user can cause (a bad file, an absurd parameter) raises a subclass of
:class:`StackplanError` whose message is one line naming the file, object or value at fault.
The CLI prints ``error: <message>`` and exits non-zero; it never shows a traceback for these.
"""

from __future__ import annotations


class StackplanError(Exception):
    """Base class of all errors caused by user input or the environment."""

    exit_code: int = 2


class InputFileError(StackplanError):
    """A file given by the user is missing, unreadable, empty or malformed."""


class GeometryError(StackplanError):
    """Geometry is unusable: no objects, zero volume, non-finite coordinates, absurd size."""


class ParameterError(StackplanError, ValueError):
    """A parameter value is out of its valid range or of the wrong kind."""


class PlanFileError(InputFileError):
    """A plan file is malformed or does not match its objects set."""


class ConfigError(InputFileError):
    """An experiment configuration is malformed; the message names the key."""


class PhysicsError(StackplanError):
    """The physics engine rejected a definition (for example a URDF that does not load)."""


class ObservationError(InputFileError):
    """An observation of a tower is malformed, or the tower it describes cannot be: objects
    inside each other or the ground, or a tower that does not stand."""
