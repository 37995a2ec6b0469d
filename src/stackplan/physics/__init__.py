"""Physics: the only package that imports pybullet.

:class:`World` owns its own client; :class:`Pose` is pure numpy and safe to use anywhere.
"""

from stackplan.physics.pose import Pose
from stackplan.physics.world import Body, Contacts, SimParams, World

__all__ = ["Body", "Contacts", "Pose", "SimParams", "World"]
