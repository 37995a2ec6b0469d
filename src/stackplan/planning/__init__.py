"""Pose planners and the plan file format.

- :mod:`~stackplan.planning.base` -- the planner interface and the data planners return.
- :mod:`~stackplan.planning.registry` -- planner names to factories.
- :mod:`~stackplan.planning.planfile` -- the versioned JSON plan file.
"""
