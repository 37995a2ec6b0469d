"""Pose planners: each takes object definitions and a random generator and returns placements.

- :mod:`~stackplan.planning.base` -- the planner interface and the data planners return.
- :mod:`~stackplan.planning.registry` -- planner names to factories (a static table).
- :mod:`~stackplan.planning.paper` -- the paper's planner, ``greedy`` (the baseline).
- :mod:`~stackplan.planning.contact` -- the default planner, ``contact``.

The plan and its file format are :mod:`stackplan.planfile`; the tower build the planners check
candidates with is :mod:`stackplan.physics.build`. Nothing here imports the judge,
:mod:`stackplan.verify`.
"""
